// SPDX-License-Identifier: MIT
#include "empc/rt_io.h"

#include <arpa/inet.h>
#include <poll.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace empc::cli::rt {
namespace {

timespec ToTimespec(std::int64_t ns) {
  timespec t;
  t.tv_sec = static_cast<time_t>(ns / 1000000000);
  t.tv_nsec = static_cast<long>(ns % 1000000000);
  return t;
}

sockaddr_in Loopback(int port) {
  sockaddr_in a;
  std::memset(&a, 0, sizeof a);
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  return a;
}

}  // namespace

std::int64_t NowNs() {
  timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1000000000 + t.tv_nsec;
}

void SleepUntilNs(std::int64_t deadline) {
  const timespec t = ToTimespec(deadline);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr) == EINTR) {
  }
}

UdpSocket::~UdpSocket() {
  if (fd_ >= 0) close(fd_);
}

static int OpenUdp() {
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) throw std::runtime_error(std::string("cannot open a UDP socket: ") + std::strerror(errno));
  return fd;
}

void UdpSocket::Bind(int port) {
  if (fd_ < 0) fd_ = OpenUdp();
  const sockaddr_in a = Loopback(port);
  if (bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0)
    throw std::runtime_error("cannot bind 127.0.0.1:" + std::to_string(port) + ": " +
                             std::strerror(errno));
}

void UdpSocket::Connect(int port) {
  if (fd_ < 0) fd_ = OpenUdp();
  const sockaddr_in a = Loopback(port);
  if (connect(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0)
    throw std::runtime_error("cannot connect to 127.0.0.1:" + std::to_string(port) + ": " +
                             std::strerror(errno));
}

int UdpSocket::port() const {
  sockaddr_in a;
  socklen_t n = sizeof a;
  if (fd_ < 0 || getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n) != 0) return -1;
  return ntohs(a.sin_port);
}

bool UdpSocket::Send(const empc_rt_packet& p, const sockaddr_in* to) {
  unsigned char buf[EMPC_RT_MAX_BYTES];
  const int n = empc_rt_encode(&p, buf);
  if (n <= 0) return false;
  const ssize_t sent =
      to ? sendto(fd_, buf, n, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(to), sizeof *to)
         : send(fd_, buf, n, MSG_DONTWAIT);
  return sent == n;
}

UdpSocket::Rx UdpSocket::ReceiveUntil(std::int64_t deadline_ns, empc_rt_packet* p,
                                      sockaddr_in* from, long* invalid) {
  unsigned char buf[EMPC_RT_MAX_BYTES + 1];  // one more: an oversized datagram is invalid
  for (;;) {
    sockaddr_in src;
    socklen_t len = sizeof src;
    const ssize_t n = recvfrom(fd_, buf, sizeof buf, MSG_DONTWAIT | MSG_TRUNC,
                               reinterpret_cast<sockaddr*>(&src), &len);
    if (n >= 0) {
      if (empc_rt_decode(buf, static_cast<int>(n), p)) {
        if (from) *from = src;
        return Rx::kPacket;
      }
      if (invalid) ++*invalid;
      continue;
    }
    if (errno == ECONNREFUSED) return Rx::kRefused;
    if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) return Rx::kError;
    const std::int64_t left = deadline_ns - NowNs();
    if (left <= 0) return Rx::kTimeout;
    pollfd pfd{fd_, POLLIN, 0};
    const timespec t = ToTimespec(left);
    ppoll(&pfd, 1, &t, nullptr);
  }
}

std::string EnterRealTime(int priority, bool* fifo, bool* locked) {
  std::string why;
  sched_param sp;
  std::memset(&sp, 0, sizeof sp);
  sp.sched_priority = priority;
  *fifo = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
  if (!*fifo) why += std::string("SCHED_FIFO ") + std::to_string(priority) + ": " + std::strerror(errno);
  *locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
  if (!*locked) why += std::string(why.empty() ? "" : "; ") + "mlockall: " + std::strerror(errno);
  return why;
}

void EnterRealTimeOrWarn(bool skip, int priority, bool* fifo, bool* locked) {
  *fifo = *locked = false;
  if (skip) return;
  const std::string why = EnterRealTime(priority, fifo, locked);
  if (!why.empty())
    std::fprintf(stderr, "warning: real-time set-up not permitted (%s); running without it\n",
                 why.c_str());
}

}  // namespace empc::cli::rt
