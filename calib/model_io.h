// The model file: one versioned JSON file holding a GenericCamera, its statistics and what it was
// calibrated from (format: docs/model-file.md). Matrices are OpenCV FileStorage matrices
// ({"type_id": "opencv-matrix", "rows", "cols", "dt", "data"}), so Python reads the file with
// cv2.FileStorage or with the json module and numpy.
#ifndef RAYCAL_CALIB_MODEL_IO_H_
#define RAYCAL_CALIB_MODEL_IO_H_

#include <cstddef>
#include <string>
#include <vector>

#include "calib/generic_camera.h"
#include "calib/statistics.h"

namespace raycal {

inline constexpr int kModelFileVersion = 1;
// The largest model file ReadModel reads: 64 MiB (a 12-megapixel camera's model is about 30 MB).
inline constexpr size_t kMaxModelFileBytes = size_t{64} << 20;

// What a model was calibrated from.
struct ModelProvenance {
  std::string set_dir;              // the captured set or corners file
  std::string board_spec;           // calib/board.h SPEC
  std::vector<std::string> images;  // every input image, in order
  std::string raycal_version;
};

// The file's text (JSON).
std::string ModelToJson(const GenericCamera& camera, const CalibrationStatistics& statistics,
                        const ModelProvenance& provenance);

// Writes the model atomically (calib/atomic_file.h). False with a sentence naming the file.
[[nodiscard]] bool WriteModel(const std::string& path, const GenericCamera& camera,
                              const CalibrationStatistics& statistics,
                              const ModelProvenance& provenance, std::string* error);

// Reads the camera (and, if not null, the provenance) of a model file. False with a sentence naming
// the file and what is wrong: unreadable, not a regular file, larger than kMaxModelFileBytes, not
// JSON, not a raycal model, a newer version, a missing field or one of the wrong type or range (by
// its path, e.g. "interpolant.control_cols"), parts that do not fit together
// (GenericCamera::IsValid).
[[nodiscard]] bool ReadModel(const std::string& path, GenericCamera* camera,
                             ModelProvenance* provenance, std::string* error);
[[nodiscard]] bool ModelFromJson(const std::string& text, GenericCamera* camera,
                                 ModelProvenance* provenance, std::string* error);

}  // namespace raycal

#endif  // RAYCAL_CALIB_MODEL_IO_H_
