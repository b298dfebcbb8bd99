// SPDX-License-Identifier: MIT
#pragma once
// Monotonic clock, absolute-deadline sleep and the UDP socket of the
// rt loop and the plant process (POSIX / Linux).

#include <netinet/in.h>

#include <cstdint>
#include <string>

#include "empc/deploy/rt_wire.h"

namespace empc::cli::rt {

std::int64_t NowNs();                      ///< CLOCK_MONOTONIC [ns]
void SleepUntilNs(std::int64_t deadline);  ///< clock_nanosleep(TIMER_ABSTIME), EINTR-safe

/// Owns a UDP socket on 127.0.0.1.
class UdpSocket {
 public:
  UdpSocket() = default;
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;
  ~UdpSocket();
  /// Binds 127.0.0.1:port (0: any free port); throws with the reason.
  void Bind(int port);
  /// Connects to 127.0.0.1:port (only that peer's datagrams are received).
  void Connect(int port);
  int port() const;  ///< local port
  /// Sends to the connected peer, or to `to`. False on failure.
  bool Send(const empc_rt_packet& p, const sockaddr_in* to = nullptr);
  enum class Rx { kPacket, kTimeout, kRefused, kError };
  /// Waits until `deadline_ns` for one valid packet (invalid datagrams are
  /// counted in *invalid and skipped). kRefused: the peer's port is closed.
  Rx ReceiveUntil(std::int64_t deadline_ns, empc_rt_packet* p, sockaddr_in* from, long* invalid);

 private:
  int fd_ = -1;
};

/// Tries SCHED_FIFO at `priority` and mlockall; returns "" when both
/// worked, else a one-line description of what was not permitted.
std::string EnterRealTime(int priority, bool* fifo, bool* locked);
/// EnterRealTime unless `skip` (--no-rt); prints one warning line on stderr
/// when something was not permitted (the process then runs without it).
void EnterRealTimeOrWarn(bool skip, int priority, bool* fifo, bool* locked);

}  // namespace empc::cli::rt
