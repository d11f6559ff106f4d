#include "acquire/capture_view.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <opencv2/highgui.hpp>
#include <opencv2/imgproc.hpp>

namespace raycal {
namespace {

constexpr double kPi = 3.14159265358979323846;
const cv::Scalar kJoinable(0, 255, 0);
const cv::Scalar kNotJoinable(0, 0, 255);
const cv::Scalar kHint(255, 0, 255);
const cv::Scalar kWarning(0, 140, 255);
const cv::Scalar kText(235, 235, 235);
const cv::Scalar kCalibrated(255, 255, 255);

cv::Mat ToBgr8(const cv::Mat& frame) {
  cv::Mat eight = frame;
  if (frame.depth() == CV_16U) frame.convertTo(eight, CV_8U, 1.0 / 257.0);
  cv::Mat bgr;
  if (eight.channels() == 1)
    cv::cvtColor(eight, bgr, cv::COLOR_GRAY2BGR);
  else
    bgr = eight.clone();
  return bgr;
}

// The outline is traced on the cells and scaled: cell corners land on pixel boundaries.
void DrawCalibratedOutline(const ValidityMask& mask, cv::Mat* picture) {
  if (mask.cells.empty()) return;
  cv::Mat cells(mask.rows, mask.cols, CV_8UC1, const_cast<uint8_t*>(mask.cells.data()));
  cv::Mat padded;  // findContours needs room around the cells to trace their outer boundary
  cv::resize(cells, padded, cv::Size(), 2, 2, cv::INTER_NEAREST);
  cv::copyMakeBorder(padded, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, 0);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(padded, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  const double scale = mask.cell_px / 2.0;
  for (std::vector<cv::Point>& contour : contours)
    for (cv::Point& point : contour)
      point = cv::Point(static_cast<int>(std::lround((point.x - 1) * scale)),
                        static_cast<int>(std::lround((point.y - 1) * scale)));
  cv::drawContours(*picture, contours, -1, kCalibrated, 2);
}

std::string Fixed(const char* format, double value) {
  char text[64];
  std::snprintf(text, sizeof(text), format, value);
  return text;
}

const cv::Scalar kPanel(30, 30, 30);
const cv::Scalar kBarFill(200, 160, 0);
const cv::Scalar kBarFull(60, 200, 40);
const cv::Scalar kBarFrame(120, 120, 120);

// The next placement as a board-shaped outline inside the hint's disk: the board's aspect, a
// trapezoid (one side foreshortened) when tilts are what the set lacks most.
void DrawPlacement(const Board& board, const CoverageHint& hint, const PoseDiversity& diversity,
                   cv::Mat* picture) {
  const double aspect = board.cols > 1 && board.rows > 1
                            ? static_cast<double>(board.rows - 1) / (board.cols - 1)
                            : 0.7;
  const double radius = std::min(hint.radius_px, picture->cols / 4.0) * 0.9;
  const double half_w = radius / std::sqrt(1.0 + aspect * aspect);
  const double half_h = half_w * aspect;
  const bool tilt = diversity.tilt < std::min({diversity.x, diversity.y, diversity.size});
  const double top = tilt ? 0.65 : 1.0;  // the far side of a tilted board looks shorter
  const cv::Point2d c(hint.centre.x(), hint.centre.y());
  std::vector<cv::Point> quad = {cv::Point(c + cv::Point2d(-half_w * top, -half_h)),
                                 cv::Point(c + cv::Point2d(half_w * top, -half_h)),
                                 cv::Point(c + cv::Point2d(half_w, half_h)),
                                 cv::Point(c + cv::Point2d(-half_w, half_h))};
  cv::polylines(*picture, quad, true, kHint, 2, cv::LINE_AA);
}

// What to change next, from the emptiest bar.
std::string Advice(const PoseDiversity& d) {
  const double lowest = std::min({d.x, d.y, d.size, d.tilt});
  if (lowest >= 1.0) return "poses: varied enough";
  if (lowest == d.tilt) return "next: tilt the board more";
  if (lowest == d.size) return "next: nearer or farther";
  if (lowest == d.x) return "next: further left or right";
  return "next: further up or down";
}

// The bars beside the picture: position (x, y), size (distance) and tilt diversity, as ROS's
// calibrator shows them, and the "enough" indicator.
void DrawGuidance(const CaptureProgress& progress, double font, int line_px, cv::Mat panel) {
  panel.setTo(kPanel);
  const std::pair<const char*, double> bars[] = {{"X", progress.diversity.x},
                                                 {"Y", progress.diversity.y},
                                                 {"Size", progress.diversity.size},
                                                 {"Tilt", progress.diversity.tilt}};
  const int label_px = 50;
  const int bar_w = panel.cols - label_px - 12;
  int y = line_px;
  cv::putText(panel, "pose diversity", cv::Point(8, y), cv::FONT_HERSHEY_SIMPLEX, font, kText, 1,
              cv::LINE_AA);
  for (const auto& [name, value] : bars) {
    y += line_px + 4;
    cv::putText(panel, name, cv::Point(8, y), cv::FONT_HERSHEY_SIMPLEX, font, kText, 1,
                cv::LINE_AA);
    const cv::Rect frame(label_px, y - line_px + 6, bar_w, line_px - 4);
    const int filled = static_cast<int>(std::lround(std::clamp(value, 0.0, 1.0) * bar_w));
    if (filled > 0)
      cv::rectangle(panel, cv::Rect(frame.x, frame.y, filled, frame.height),
                    value >= 1.0 ? kBarFull : kBarFill, cv::FILLED);
    cv::rectangle(panel, frame, kBarFrame, 1);
  }
  y += 2 * line_px;
  cv::putText(panel, Fixed("coverage %.0f%%", 100.0 * progress.coverage_fraction), cv::Point(8, y),
              cv::FONT_HERSHEY_SIMPLEX, font, kText, 1, cv::LINE_AA);
  y += line_px;
  cv::putText(panel, Advice(progress.diversity), cv::Point(8, y), cv::FONT_HERSHEY_SIMPLEX,
              font * 0.9, kHint, 1, cv::LINE_AA);
  y += line_px;
  const std::string errors = progress.rms_px < 0.0 ? std::string("calibration: not yet")
                             : progress.held_out_px < 0.0
                                 ? Fixed("rms %.2f px, held-out -", progress.rms_px)
                                 : Fixed("rms %.2f px, held-out ", progress.rms_px) +
                                       Fixed("%.2f px", progress.held_out_px);
  cv::putText(panel, errors, cv::Point(8, y), cv::FONT_HERSHEY_SIMPLEX, font * 0.9, kText, 1,
              cv::LINE_AA);
  y += line_px + 8;
  const cv::Rect box(8, y, panel.cols - 16, 2 * line_px);
  if (progress.enough) {
    cv::rectangle(panel, box, kBarFull, cv::FILLED);
    cv::putText(panel, "ENOUGH: press Q", cv::Point(box.x + 8, box.y + line_px + line_px / 3),
                cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(0, 0, 0), 2, cv::LINE_AA);
  } else {
    cv::rectangle(panel, box, kBarFrame, 1);
    cv::putText(panel, "not enough yet", cv::Point(box.x + 8, box.y + line_px + line_px / 3),
                cv::FONT_HERSHEY_SIMPLEX, font, kText, 1, cv::LINE_AA);
  }
}

}  // namespace

cv::Mat DrawCaptureOverlay(const CaptureSession& session, CoverageLayer* layer) {
  const CoverageMap* coverage = session.coverage();
  if (session.last_frame().empty() || coverage == nullptr) return cv::Mat();
  const cv::Mat frame = ToBgr8(session.last_frame());
  CoverageLayer local;
  if (layer == nullptr) layer = &local;
  layer->Update(*coverage);
  cv::Mat picture = RenderCoverage(*layer, frame);
  DrawCalibratedOutline(session.CalibratedRegion(), &picture);

  const double font = std::max(0.45, picture.cols / 1700.0);
  const int line_px = static_cast<int>(std::lround(26 * font / 0.45 * 0.75));
  const CoverageHint hint = coverage->NextBoardHint();
  const CaptureProgress progress = session.Progress();
  if (hint.any) {
    const cv::Point centre(static_cast<int>(hint.centre.x()), static_cast<int>(hint.centre.y()));
    DrawPlacement(session.board(), hint, progress.diversity, &picture);
    cv::drawMarker(picture, centre, kHint, cv::MARKER_CROSS, 20, 2);
    cv::putText(picture, "next board here", centre + cv::Point(12, -12), cv::FONT_HERSHEY_SIMPLEX,
                font, kHint, 1, cv::LINE_AA);
  }

  const FrameDecision& decision = session.last_decision();
  const CandidateCoverage& candidate = decision.coverage;
  const cv::Scalar points_colour = candidate.joinable ? kJoinable : kNotJoinable;
  for (const DetectedPoint& point : decision.detection.points)
    cv::circle(picture,
               cv::Point(static_cast<int>(point.pixel.x()), static_cast<int>(point.pixel.y())), 3,
               points_colour, cv::FILLED);
  if (candidate.pose.valid) {
    std::string overlap = candidate.against.empty() ? std::string("first grid")
                                                    : std::to_string(candidate.overlap_points) +
                                                          " pts on " + candidate.against;
    const cv::Point at(static_cast<int>(candidate.pose.centre.x()),
                       static_cast<int>(candidate.pose.centre.y()));
    cv::putText(picture, overlap, at, cv::FONT_HERSHEY_SIMPLEX, font, points_colour, 2,
                cv::LINE_AA);
    if (decision.verdict == FrameVerdict::kNotNew)
      cv::putText(picture, "adds nothing new", at + cv::Point(0, line_px), cv::FONT_HERSHEY_SIMPLEX,
                  font, kWarning, 2, cv::LINE_AA);
  }

  // The status band under the frame and the guidance panel beside it.
  std::string poses = "accepted tilt/scale:";
  const std::vector<AcceptedBoard>& boards = coverage->boards();
  const double first_scale = boards.empty() ? 1.0 : boards.front().pose.pixels_per_metre;
  for (size_t i = boards.size() > 8 ? boards.size() - 8 : 0; i < boards.size(); ++i)
    poses += Fixed(" %.0f", boards[i].pose.tilt_rad * 180.0 / kPi) + "deg/" +
             Fixed("%.2f", boards[i].pose.pixels_per_metre / first_scale);
  const std::string lines[] = {
      // The acceptance mode first: the progress can run past the frame's width.
      std::string(session.auto_accept() ? "auto ON | " : "auto OFF | ") + progress.OneLine(),
      std::string(FrameVerdictName(decision.verdict)) + ": " + decision.reason, poses,
      "SPACE accept   A auto on/off   U undo   Q finish"};
  const int band_px = line_px * 4 + line_px / 2;
  cv::Mat shown(picture.rows + band_px, picture.cols + kGuidancePanelPx, CV_8UC3, kPanel);
  picture.copyTo(shown(cv::Rect(0, 0, picture.cols, picture.rows)));
  DrawGuidance(progress, font, line_px,
               shown(cv::Rect(picture.cols, 0, kGuidancePanelPx, picture.rows)));
  for (int i = 0; i < 4; ++i) {
    const cv::Scalar colour =
        (i == 1 && decision.verdict == FrameVerdict::kNotNew) ? kWarning : kText;
    cv::putText(shown, lines[i], cv::Point(8, picture.rows + line_px * (i + 1)),
                cv::FONT_HERSHEY_SIMPLEX, font, colour, 1, cv::LINE_AA);
  }
  return shown;
}

ViewAction ActionOfKey(int key) {
  if (key < 0) return ViewAction::kNone;
  switch (key) {
    case ' ':
    case '\r':
    case '\n':
    case 0xff0d:
    case 0xff8d:
      return ViewAction::kAccept;
    case 'a':
    case 'A':
      return ViewAction::kToggleAuto;
    case 'u':
    case 'U':
    case 8:
    case 0xff08:
      return ViewAction::kUndo;
    case 'q':
    case 'Q':
    case 27:
    case 0xff1b:
      return ViewAction::kFinish;
    default:
      return ViewAction::kNone;
  }
}

std::unique_ptr<CaptureView> CaptureView::Open(const std::string& title, std::string* error) {
  if (std::getenv("DISPLAY") == nullptr && std::getenv("WAYLAND_DISPLAY") == nullptr) {
    *error =
        "there is no display to open the capture window on (DISPLAY is not set); use --headless";
    return nullptr;
  }
  try {
    cv::namedWindow(title, cv::WINDOW_AUTOSIZE);
  } catch (const cv::Exception& e) {
    *error = "could not open the capture window (" + e.msg + "); use --headless";
    return nullptr;
  }
  return std::unique_ptr<CaptureView>(new CaptureView(title));
}

CaptureView::~CaptureView() {
  try {
    cv::destroyWindow(title_);
    cv::waitKey(1);
  } catch (const cv::Exception&) {
  }
}

ViewAction CaptureView::ShowAndPoll(const CaptureSession& session, int wait_ms) {
  return ShowAndPoll(DrawCaptureOverlay(session, &layer_), wait_ms);
}

ViewAction CaptureView::ShowAndPoll(const cv::Mat& overlay, int wait_ms) {
  if (!overlay.empty()) cv::imshow(title_, overlay);
  const ViewAction action = ActionOfKey(cv::waitKeyEx(std::max(1, wait_ms)));
  if (!overlay.empty() && cv::getWindowProperty(title_, cv::WND_PROP_VISIBLE) < 1.0)
    return ViewAction::kFinish;
  return action;
}

}  // namespace raycal
