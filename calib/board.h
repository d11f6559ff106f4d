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
//   charuco: the (COLS-1)x(ROWS-1) inner chessboard corners, ((col + 1) * SQUARE, (row + 1) *
//   SQUARE, 0)
//            with the board's outer corner at the origin, as OpenCV's CharucoBoard numbers them.
//
// Smallest sizes (the parser refuses smaller ones, naming the smallest board that works):
//   checkerboard 3x3 inner corners: OpenCV's checkerboard detectors need more than 2 each way.
//   circles, acircles 3x3 points: with 2 points along a row or a column there is no middle point
//            to test the lattice by, so any four blobs that make a quadrilateral pass as a 2x2 grid
//            (the black squares of a checkerboard do).
//   charuco 3x3 squares (2x2 corners), and no more markers (COLS * ROWS / 2, rounded down) than
//            the dictionary has: OpenCV numbers a board's markers 0, 1, ... in the dictionary.
//
// Board kinds. Everything calib knows of one kind (its SPEC, smallest size, point grid and layout,
// numbering) is one BoardKindSpec in calib/board.cc's table; what acquire adds (how the board is
// drawn and which detector finds it) is one entry per kind in acquire/board_kinds.cc. A new kind
// is a BoardKind value and one entry in each of the two tables.
#ifndef RAYCAL_CALIB_BOARD_H_
#define RAYCAL_CALIB_BOARD_H_

#include <Eigen/Core>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace raycal {

enum class BoardKind { kCheckerboard, kCircles, kAsymmetricCircles, kCharuco };
// The number of BoardKind values: the size of calib's and acquire's tables of kinds.
inline constexpr int kNumBoardKinds = 4;

struct Board;

// One board kind, as calib sees it.
struct BoardKindSpec {
  BoardKind kind;
  std::string_view name;  // the SPEC's first field
  std::string_view form;  // the SPEC's form, e.g. "checkerboard:COLSxROWS:SQUARE"
  // Smallest COLS and ROWS, and why (completes "the smallest <name> is <min>x<min> <unit>").
  int min_size;
  std::string_view size_unit;
  std::string_view min_size_reason;
  // Points per row and column: COLS - points_inset, ROWS - points_inset.
  int points_inset;
  // Position of the point at (col, row) of the point grid, in units of SQUARE.
  Eigen::Vector2d (*point_in_squares)(int col, int row);
  // True when the board itself tells its points apart (ChArUco markers): detections are never
  // relabelled by the symmetries of the point lattice (acquire/detect/grid_orientation.h).
  bool numbered_by_markers;
  // The SPEC fields after SQUARE (charuco: MARKER and DICT), or none when nullptr.
  int extra_fields;
  bool (*parse_extra)(std::span<const std::string> fields, const std::string& spec, Board* board,
                      std::string* error);
  std::string (*extra_spec)(const Board& board);
};

// The descriptor of `kind`, and all of them (in BoardKind order).
const BoardKindSpec& KindSpec(BoardKind kind);
std::span<const BoardKindSpec> BoardKindSpecs();

// The predefined ArUco dictionaries a ChArUco SPEC may name (OpenCV's
// cv::aruco::PREDEFINED_DICTIONARY_NAME spelling, in that enum's order) and their sizes.
struct ArucoDictionarySpec {
  std::string_view name;
  int markers;
};
inline constexpr ArucoDictionarySpec kArucoDictionaries[] = {
    {"DICT_4X4_50", 50},        {"DICT_4X4_100", 100},         {"DICT_4X4_250", 250},
    {"DICT_4X4_1000", 1000},    {"DICT_5X5_50", 50},           {"DICT_5X5_100", 100},
    {"DICT_5X5_250", 250},      {"DICT_5X5_1000", 1000},       {"DICT_6X6_50", 50},
    {"DICT_6X6_100", 100},      {"DICT_6X6_250", 250},         {"DICT_6X6_1000", 1000},
    {"DICT_7X7_50", 50},        {"DICT_7X7_100", 100},         {"DICT_7X7_250", 250},
    {"DICT_7X7_1000", 1000},    {"DICT_ARUCO_ORIGINAL", 1024}, {"DICT_APRILTAG_16h5", 30},
    {"DICT_APRILTAG_25h9", 35}, {"DICT_APRILTAG_36h10", 2320}, {"DICT_APRILTAG_36h11", 587},
};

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

  const BoardKindSpec& Spec() const { return KindSpec(kind); }
  // Grid of points (inner corners for checkerboard and charuco, centres for circles).
  int PointCols() const { return cols - Spec().points_inset; }
  int PointRows() const { return rows - Spec().points_inset; }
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
[[nodiscard]] bool ParseBoardSpec(const std::string& spec, Board* board, std::string* error);

}  // namespace raycal

#endif  // RAYCAL_CALIB_BOARD_H_
