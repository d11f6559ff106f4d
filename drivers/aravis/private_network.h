// Moves the calling thread into a new, private network namespace whose only interface is a
// loopback brought up here, for the GigE Vision tests and benchmarks: Aravis's device discovery
// broadcasts on every interface, and even opening a camera by address must never reach a real
// network. Threads and child processes started afterwards by this thread inherit the namespace, so
// call this first, before Aravis (or anything else) starts threads.
//
// Needs CAP_SYS_ADMIN (root, as in CI). Returns false with a sentence in *error when the kernel
// refuses (callers skip their test), or when the new namespace holds any interface but "lo".
#ifndef RAYCAL_DRIVERS_ARAVIS_PRIVATE_NETWORK_H_
#define RAYCAL_DRIVERS_ARAVIS_PRIVATE_NETWORK_H_

#include <string>

namespace raycal {

[[nodiscard]] bool EnterPrivateNetwork(std::string* error);

}  // namespace raycal

#endif  // RAYCAL_DRIVERS_ARAVIS_PRIVATE_NETWORK_H_
