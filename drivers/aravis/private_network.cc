#include "drivers/aravis/private_network.h"

#include <ifaddrs.h>
#include <net/if.h>
#include <sched.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace raycal {
namespace {

bool BringLoopbackUp(std::string* error) {
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    *error = std::string("cannot open a socket in the private network: ") + std::strerror(errno);
    return false;
  }
  ifreq request{};
  std::strncpy(request.ifr_name, "lo", IFNAMSIZ - 1);
  bool ok = ioctl(fd, SIOCGIFFLAGS, &request) == 0;
  if (ok) {
    request.ifr_flags |= IFF_UP;
    ok = ioctl(fd, SIOCSIFFLAGS, &request) == 0;
  }
  if (!ok)
    *error = std::string("cannot bring up lo in the private network: ") + std::strerror(errno);
  close(fd);
  return ok;
}

bool OnlyLoopbackExists(std::string* error) {
  ifaddrs* addresses = nullptr;
  if (getifaddrs(&addresses) != 0) {
    *error = std::string("cannot list network interfaces: ") + std::strerror(errno);
    return false;
  }
  bool only_loopback = true;
  for (const ifaddrs* it = addresses; it != nullptr; it = it->ifa_next) {
    if (std::strcmp(it->ifa_name, "lo") != 0) {
      only_loopback = false;
      *error = std::string("the private network unexpectedly holds interface ") + it->ifa_name;
    }
  }
  freeifaddrs(addresses);
  return only_loopback;
}

}  // namespace

bool EnterPrivateNetwork(std::string* error) {
  if (unshare(CLONE_NEWNET) != 0) {
    *error = std::string("cannot create a private network namespace (unshare(CLONE_NEWNET): ") +
             std::strerror(errno) + "); run as root or with CAP_SYS_ADMIN";
    return false;
  }
  return BringLoopbackUp(error) && OnlyLoopbackExists(error);
}

}  // namespace raycal
