// Rendered rig sets (`raycal render rig`): several analytic cameras fixed together, boards seen by
// two or more of them at once, written as a rig set (acquire/rig_set.h, docs/rig-set.md) with the
// ground truth of every camera in the rig frame (docs/ground-truth.md, "Rig").
#ifndef RAYCAL_ACQUIRE_RENDER_RENDER_RIG_H_
#define RAYCAL_ACQUIRE_RENDER_RENDER_RIG_H_

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "acquire/render/renderer.h"
#include "calib/board.h"
#include "calib/synthetic/analytic_camera.h"
#include "calib/synthetic/synthetic_rig.h"

namespace raycal {

struct RenderRigCamera {
  std::string name;  // its folder in the rig set
  std::unique_ptr<AnalyticCamera> camera;
  Eigen::Isometry3d rig_from_camera = Eigen::Isometry3d::Identity();  // metres
};

// The rig of `raycal render rig`: "left" (pinhole, the rig frame), "right" (pinhole 0.12 m along x,
// turned 8 degrees about y) and "wide" (the 195-degree fisheye 0.08 m along -x, 0.02 m along y,
// 0.01 m along z, turned -15 degrees about y); every camera at its default image size.
std::vector<RenderRigCamera> MakeRenderRig();

// The SyntheticRigCamera view of the rig (pointers into `rig`).
std::vector<SyntheticRigCamera> SyntheticRigCameras(const std::vector<RenderRigCamera>& rig);

// Writes the rig set in `dir` (new or empty): one captured set per camera (RenderCapturedSet) with
// a frame for every instant, NNNN.png as the instant's name, so that every camera records every
// instant (a synchronised capture: the board is absent from, or only partly in, some cameras'
// frames), each camera's noise seeded with options.render.seed + its index; then dir/gt/rig.json,
// the cameras' rig_from_camera and each instant's rig_from_board. False with a sentence naming the
// file.
[[nodiscard]] bool RenderRigSet(const std::vector<RenderRigCamera>& rig, const Board& board,
                                const std::vector<SyntheticRigInstant>& instants,
                                const RenderSetOptions& options, const std::string& dir,
                                std::string* error);

}  // namespace raycal

#endif  // RAYCAL_ACQUIRE_RENDER_RENDER_RIG_H_
