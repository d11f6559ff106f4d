// ChArUco boards through OpenCV 4.6's contrib aruco module. Everything that names the aruco API is
// in this file, so a newer OpenCV (objdetect's cv::aruco::CharucoDetector) replaces only it.
// Markers number the corners absolutely: partial views are detected and never relabelled.
// Inverted boards (white squares and markers on black, e.g. caliscope's): when the image gives no
// marker, its negative is searched too; the negative of an inverted board is an ordinary one.
#include <algorithm>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "acquire/aruco_dictionary.h"
#include "acquire/detect/detectors.h"

namespace raycal {
namespace {

class CharucoDetector : public Detector {
 public:
  CharucoDetector(const Board& board, cv::Ptr<cv::aruco::Dictionary> dictionary)
      : board_(board),
        dictionary_(dictionary),
        charuco_(cv::aruco::CharucoBoard::create(board.cols, board.rows,
                                                 static_cast<float>(board.square_m),
                                                 static_cast<float>(board.marker_m), dictionary)),
        parameters_(cv::aruco::DetectorParameters::create()) {
    parameters_->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  }

  bool Detect(const cv::Mat& image, Detection* detection, std::string* error) override {
    cv::Mat gray;
    if (!ToGray8(image, &gray, error)) return false;
    detection->points.clear();
    std::vector<std::vector<cv::Point2f>> marker_corners, rejected;
    std::vector<int> marker_ids;
    cv::aruco::detectMarkers(gray, dictionary_, marker_corners, marker_ids, parameters_, rejected);
    if (marker_ids.empty()) {
      cv::Mat negative = 255 - gray;
      cv::aruco::detectMarkers(negative, dictionary_, marker_corners, marker_ids, parameters_,
                               rejected);
      if (marker_ids.empty()) return true;
      gray = negative;  // corners are interpolated and refined on the board's ordinary polarity
    }
    std::vector<cv::Point2f> corners;
    std::vector<int> ids;
    cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, gray, charuco_, corners, ids);
    for (size_t i = 0; i < ids.size(); ++i)
      detection->points.push_back({ids[i], Eigen::Vector2d(corners[i].x, corners[i].y)});
    std::sort(
        detection->points.begin(), detection->points.end(),
        [](const DetectedPoint& a, const DetectedPoint& b) { return a.point_id < b.point_id; });
    RefineCheckerboardCorners(gray, board_, detection);
    return true;
  }

 private:
  const Board board_;
  cv::Ptr<cv::aruco::Dictionary> dictionary_;
  cv::Ptr<cv::aruco::CharucoBoard> charuco_;
  cv::Ptr<cv::aruco::DetectorParameters> parameters_;
};

}  // namespace

std::unique_ptr<Detector> MakeCharucoDetector(const Board& board, const DetectorOptions& options,
                                              std::string* error) {
  int id = 0;
  if (!ArucoDictionaryId(board.dictionary, &id, error)) return nullptr;
  return std::make_unique<CharucoDetector>(board, cv::aruco::getPredefinedDictionary(id));
}

}  // namespace raycal
