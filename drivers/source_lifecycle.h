// LifecycleSource: the FrameSource life cycle (drivers/frame_source.h), kept in one place for every
// backend. A backend derives from it and implements the Do* steps; the public calls check the
// order and answer kWrongState (or kUnsupported for a trigger the source does not have) before a
// step runs, so a step only ever runs in the state written beside it.
//
//   opened --Configure--> configured --Start--> streaming --Stop--> configured
//
// - Configure in opened or configured (again) state; a refused Configure leaves the source
//   unconfigured, so Start then needs a Configure that succeeds.
// - Start in configured state only; a refused Start leaves it configured.
// - NextFrame, and Trigger, while streaming only. Losing the camera does not leave the streaming
//   state: NextFrame keeps answering kDeviceLost until Stop, and Start then reopens it.
// - Stop while streaming only; afterwards the source is configured, whatever the step answered.
// - Trigger: kUnsupported on a source built without a software trigger; kWrongState unless
//   streaming with StreamConfig::software_trigger. Configure with software_trigger on a source
//   without one is kUnsupported, as is Configure with a trigger_line that Controls() does not list.
// - LockAutoExposure: kUnsupported unless Controls().auto_exposure_lock; kWrongState unless
//   streaming.
//
// All calls come from the consumer's thread (frame_source.h), so the state needs no lock. The
// destructor of a backend must release a streaming device itself (streaming() tells).
#ifndef RAYCAL_DRIVERS_SOURCE_LIFECYCLE_H_
#define RAYCAL_DRIVERS_SOURCE_LIFECYCLE_H_

#include <chrono>
#include <string>

#include "drivers/frame_source.h"

namespace raycal {

class LifecycleSource : public FrameSource {
 public:
  Status Configure(const StreamConfig& config) final;
  Status Start() final;
  Status NextFrame(Frame* frame, std::chrono::milliseconds timeout) final;
  Status Stop() final;
  Status Trigger() final;
  Status LockAutoExposure() final;

 protected:
  // `name` says which source a wrong-state message is about ("/dev/video0", "camera
  // '127.0.0.1'"); `has_software_trigger` whether Configure may ask for one.
  LifecycleSource(std::string name, bool has_software_trigger);

  virtual Status DoConfigure(const StreamConfig& config) = 0;  // opened or configured
  virtual Status DoStart() = 0;                                // configured
  virtual Status DoNextFrame(Frame* frame, std::chrono::milliseconds timeout) = 0;  // streaming
  virtual Status DoStop() = 0;                                                      // streaming
  // Streaming with a software-triggered configuration; only on sources that have a trigger.
  virtual Status DoTrigger();
  // Streaming; only on sources whose Controls() say auto_exposure_lock.
  virtual Status DoLockAutoExposure();

  bool streaming() const { return state_ == State::kStreaming; }
  // The configuration of the last Configure that succeeded.
  const StreamConfig& config() const { return config_; }

 private:
  enum class State { kOpened, kConfigured, kStreaming };

  Status WrongState(const std::string& what) const;

  const std::string name_;
  const bool has_software_trigger_;
  State state_ = State::kOpened;
  StreamConfig config_;
};

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_SOURCE_LIFECYCLE_H_
