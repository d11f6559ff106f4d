#include "drivers/source_lifecycle.h"

#include <algorithm>
#include <utility>

namespace raycal {

LifecycleSource::LifecycleSource(std::string name, bool has_software_trigger)
    : name_(std::move(name)), has_software_trigger_(has_software_trigger) {}

Status LifecycleSource::WrongState(const std::string& what) const {
  return Status(StatusCode::kWrongState, name_ + ": " + what);
}

Status LifecycleSource::Configure(const StreamConfig& config) {
  if (state_ == State::kStreaming) {
    return WrongState("Configure() while streaming; call Stop() first");
  }
  if (config.software_trigger && !has_software_trigger_) {
    return Status(StatusCode::kUnsupported,
                  name_ + " has no software trigger: it free-runs, so configure it without one");
  }
  if (!config.trigger_line.empty()) {
    const std::vector<std::string> lines = Controls().trigger_lines;
    if (std::find(lines.begin(), lines.end(), config.trigger_line) == lines.end()) {
      std::string offered;
      for (const std::string& line : lines) offered += (offered.empty() ? "" : ", ") + line;
      return Status(StatusCode::kUnsupported,
                    name_ + " has no hardware trigger input '" + config.trigger_line + "'" +
                        (offered.empty() ? std::string(": it has none") : "; it has " + offered));
    }
  }
  state_ = State::kOpened;
  Status status = DoConfigure(config);
  if (!status.ok()) return status;
  config_ = config;
  state_ = State::kConfigured;
  return Status::Ok();
}

Status LifecycleSource::Start() {
  if (state_ == State::kStreaming) return WrongState("Start() while streaming; call Stop() first");
  if (state_ != State::kConfigured) {
    return WrongState("Start() before a Configure() that succeeded");
  }
  Status status = DoStart();
  if (!status.ok()) return status;
  state_ = State::kStreaming;
  return Status::Ok();
}

Status LifecycleSource::NextFrame(Frame* frame, std::chrono::milliseconds timeout) {
  if (state_ != State::kStreaming) return WrongState("NextFrame() before Start()");
  return DoNextFrame(frame, timeout);
}

Status LifecycleSource::Stop() {
  if (state_ != State::kStreaming) return WrongState("Stop() without Start()");
  Status status = DoStop();
  state_ = State::kConfigured;
  return status;
}

Status LifecycleSource::Trigger() {
  if (!has_software_trigger_) {
    return Status(StatusCode::kUnsupported, name_ + " has no software trigger");
  }
  if (state_ != State::kStreaming) return WrongState("Trigger() before Start()");
  if (!config_.software_trigger) {
    return WrongState("Trigger() on a free-running stream; configure software_trigger to use it");
  }
  return DoTrigger();
}

Status LifecycleSource::LockAutoExposure() {
  if (!Controls().auto_exposure_lock) {
    return Status(StatusCode::kUnsupported, name_ + " cannot lock an automatic exposure");
  }
  if (state_ != State::kStreaming) return WrongState("LockAutoExposure() before Start()");
  return DoLockAutoExposure();
}

Status LifecycleSource::DoLockAutoExposure() {
  return Status(StatusCode::kUnsupported, name_ + " cannot lock an automatic exposure");
}

Status LifecycleSource::DoTrigger() {
  return Status(StatusCode::kUnsupported, name_ + " has no software trigger");
}

}  // namespace raycal
