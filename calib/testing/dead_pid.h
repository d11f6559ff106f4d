// A PID that names no process, for tests of the removal of temporary files that dead writers left
// (calib/atomic_file.h). Header only.
#ifndef RAYCAL_CALIB_TESTING_DEAD_PID_H_
#define RAYCAL_CALIB_TESTING_DEAD_PID_H_

#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

namespace raycal {

// A child that has exited and been reaped: its PID is free until the system reuses it.
inline pid_t DeadPid() {
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  int status = 0;
  ::waitpid(child, &status, 0);
  return child;
}

}  // namespace raycal

#endif  // RAYCAL_CALIB_TESTING_DEAD_PID_H_
