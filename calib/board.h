// Planar calibration boards: the board SPEC strings of the `raycal` contract and the positions of
// their points on the board plane.
//
// SPEC forms (sizes in metres):
//   checkerboard:COLSxROWS:SQUARE          COLSxROWS inner corners, e.g. checkerboard:9x6:0.025
//   circles:COLSxROWS:SPACING              symmetric circle grid, centre spacing SPACING
//   acircles:COLSxROWS:SPACING             asymmetric circle grid (OpenCV layout, see below)
//   charuco:COLSxROWS:SQUARE:MARKER:DICT   COLSxROWS squares, an OpenCV aruco dictionary name
//
// Board frame: x along the columns, y along the rows, z = 0 on the board, metres. Points are
// numbered row-major from the board's first point: id = row * cols + col. Their positions:
//   checkerboard, circles: (col * SQUARE, row * SQUARE, 0)
//   acircles: (( 2 * col + row % 2) * SPACING, row * SPACING, 0), as OpenCV's
//             findCirclesGrid(CALIB_CB_ASYMMETRIC_GRID) numbers them (COLS points per row)
//   charuco: the (COLS-1)x(ROWS-1) inner chessboard corners, ((col + 1) * SQUARE, (row + 1) * SQUARE, 0)
//            with the board's outer corner at the origin, as OpenCV's CharucoBoard numbers them.
#ifndef RAYCAL_CALIB_BOARD_H_
#define RAYCAL_CALIB_BOARD_H_

#include <string>
#include <vector>

#include <Eigen/Core>

namespace raycal {

enum class BoardKind { kCheckerboard, kCircles, kAsymmetricCircles, kCharuco };

struct Board {
  BoardKind kind = BoardKind::kCheckerboard;
  // Points per row and per column (for charuco: squares; see PointCols()).
  int cols = 0;
  int rows = 0;
  // Square size or circle spacing, metres.
  double square_m = 0.0;
  // ChArUco only: marker side in metres and the OpenCV dictionary name, e.g. "DICT_6X6_250".
  double marker_m = 0.0;
  std::string dictionary;

  // Grid of points (inner corners for checkerboard and charuco, centres for circles).
  int PointCols() const;
  int PointRows() const;
  int NumPoints() const { return PointCols() * PointRows(); }
  // Position of point `id` in the board frame, metres (z = 0 omitted).
  Eigen::Vector2d PointInBoard(int id) const;
  std::vector<Eigen::Vector2d> PointsInBoard() const;
  // Largest distance between two board points, metres.
  double Diameter() const;
  // The SPEC string this board parses from.
  std::string ToSpec() const;
};

// Parses a board SPEC. Returns false and a sentence in *error naming what is wrong.
bool ParseBoardSpec(const std::string& spec, Board* board, std::string* error);

}  // namespace raycal

#endif  // RAYCAL_CALIB_BOARD_H_
