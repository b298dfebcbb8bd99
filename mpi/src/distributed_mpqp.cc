// SPDX-License-Identifier: MIT
// Master/worker evaluation of the mp-QP explorer's work items over Boost.MPI,
// and the master's checkpoints (docs/mpi.md).
#include "empc/mpi/distributed_mpqp.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <boost/archive/binary_iarchive.hpp>
#include <boost/archive/binary_oarchive.hpp>
#include <boost/mpi/packed_iarchive.hpp>
#include <boost/mpi/packed_oarchive.hpp>
#include <boost/mpi/request.hpp>
#include <boost/mpi/status.hpp>

#include "empc/regions/table_io.h"
#include "protocol.h"
#include "serialize.h"

namespace empc::mpi {
namespace internal {

// Receives the master's next message without spinning a core while idle
// (Open MPI's blocking receive busy-polls: during the master's serial phases
// and its table build that would take the core from it): poll, yield, then
// sleep with backoff up to 200 us.
boost::mpi::status WaitFromMaster(const boost::mpi::communicator& world, boost::mpi::packed_iarchive& in) {
  int idle = 0;
  for (;;) {
    if (auto p = world.iprobe(0, boost::mpi::any_tag)) return world.recv(0, p->tag(), in);
    if (++idle < 50) {
      std::this_thread::yield();
    } else {
      std::this_thread::sleep_for(std::chrono::microseconds(std::min(200, 10 * (idle - 49))));
    }
  }
}

}  // namespace internal

namespace {

namespace bm = boost::mpi;
using offline::MpqpOptions;
using offline::MpqpProblem;
using offline::MpqpSolution;
using offline::internal::Clock;
using offline::internal::MpqpState;
using offline::internal::QpOutcome;
using offline::internal::RegionResult;
using offline::internal::Scaled;
using offline::internal::Workspace;

using namespace internal;  // NOLINT: tags and worker helpers

double Seconds(Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); }

// Evaluation counters (qp/lp solves, redundant LPs, ray facets) of a rank.
struct Counters {
  long qp = 0, lp = 0, redundant = 0, ray = 0, inconsistent = 0;
  template <class Ar>
  void serialize(Ar& ar, unsigned) {
    ar & qp & lp & redundant & ray & inconsistent;
  }
  static Counters Of(const Workspace& ws) {
    return {ws.qp_solves, ws.lp_solves, ws.lp_redundant, ws.ray_facets, ws.inconsistent};
  }
};

// What a worker needs to evaluate items: the problem and the tolerances.
struct ProblemMessage {
  MpqpProblem problem;
  MpqpOptions options;
  template <class Ar>
  void serialize(Ar& ar, unsigned) {
    ar & problem & options;
  }
};

// A chunk of QP items: indices, points, warm-start sets (empty = cold).
struct QpChunk {
  std::vector<int> index;
  std::vector<Eigen::VectorXd> s;
  std::vector<std::vector<int>> warm;
  std::vector<char> has_warm;
  template <class Ar>
  void serialize(Ar& ar, unsigned) {
    ar & index & s & warm & has_warm;
  }
};
struct QpChunkResult {
  std::vector<int> index;
  std::vector<int> outcome;
  std::vector<std::vector<int>> W;
  Counters counters;
  template <class Ar>
  void serialize(Ar& ar, unsigned) {
    ar & index & outcome & W & counters;
  }
};
struct RegionChunk {
  std::vector<int> index;
  std::vector<std::vector<int>> W;
  std::vector<Eigen::VectorXd> s;
  template <class Ar>
  void serialize(Ar& ar, unsigned) {
    ar & index & W & s;
  }
};
struct RegionChunkResult {
  std::vector<int> index;
  std::vector<RegionResult> results;
  Counters counters;
  template <class Ar>
  void serialize(Ar& ar, unsigned) {
    ar & index & results & counters;
  }
};

// ---- worker -------------------------------------------------------------

// A problem's work items, until kEndProblem (true) or kQuit (false; the
// master gave up). The kProblem message is `first`.
bool ServeProblem(const bm::communicator& world, bm::packed_iarchive& first) {
  ProblemMessage pm;
  first >> pm;
  const MpqpOptions options = pm.options;
  const Scaled S = offline::internal::MakeScaled(pm.problem);
  Workspace ws;
  offline::internal::SetupWorkspace(S, ws);
  for (;;) {
    bm::packed_iarchive in(world);
    const bm::status st = WaitFromMaster(world, in);
    switch (st.tag()) {
      case kEndProblem:
        return true;
      case kQuit:
        return false;
      case kQp: {
        QpChunk c;
        in >> c;
        QpChunkResult r;
        r.index = c.index;
        r.outcome.resize(c.index.size());
        r.W.resize(c.index.size());
        for (std::size_t i = 0; i < c.index.size(); ++i) {
          r.outcome[i] = static_cast<int>(
              offline::internal::SolveAt(S, ws, c.s[i], c.has_warm[i] ? &c.warm[i] : nullptr, &r.W[i]));
        }
        r.counters = Counters::Of(ws);
        bm::packed_oarchive out(world);
        out << r;
        world.send(0, kResult, out);
        break;
      }
      case kRegion: {
        RegionChunk c;
        in >> c;
        RegionChunkResult r;
        r.index = c.index;
        r.results.resize(c.index.size());
        for (std::size_t i = 0; i < c.index.size(); ++i)
          offline::internal::ComputeRegionItem(S, options, ws, c.W[i], c.s[i], &r.results[i]);
        r.counters = Counters::Of(ws);
        bm::packed_oarchive out(world);
        out << r;
        world.send(0, kResult, out);
        break;
      }
      default:
        throw std::runtime_error("empc-mpi worker: unexpected message tag " + std::to_string(st.tag()));
    }
  }
}

// ---- master -------------------------------------------------------------

class MpiExecutor final : public offline::internal::MpqpExecutor {
 public:
  MpiExecutor(const bm::communicator& world, const MpqpProblem& problem, const DistributedOptions& d,
              CommStats* stats)
      : world_(world), problem_(problem), dist_(d), stats_(stats), worker_counters_(world.size()) {}

  void Start(const Scaled& S, const MpqpOptions& o) override {
    S_ = &S;
    o_ = &o;
    offline::internal::SetupWorkspace(S, ws_);
    ProblemMessage pm{problem_, o};
    const auto t = Clock::now();
    for (int r = 1; r < world_.size(); ++r) {
      bm::packed_oarchive out(world_);
      out << pm;
      world_.send(r, kProblem, out);
      Sent(out.size());
    }
    stats_->send_seconds += Seconds(t);
  }

  int Parallelism() const override { return world_.size(); }

  void SolveQps(const std::vector<const Eigen::VectorXd*>& s, const std::vector<const std::vector<int>*>& warm,
                std::vector<QpOutcome>* out, std::vector<std::vector<int>>* W) override {
    out->assign(s.size(), QpOutcome::kFailure);
    W->assign(s.size(), {});
    Dispatch(
        static_cast<int>(s.size()), Clock::time_point::max(), kQp,
        [&](int b, int e, bm::packed_oarchive& ar) {
          QpChunk c;
          for (int i = b; i < e; ++i) {
            c.index.push_back(i);
            c.s.push_back(*s[i]);
            c.has_warm.push_back(warm[i] != nullptr);
            c.warm.push_back(warm[i] ? *warm[i] : std::vector<int>());
          }
          ar << c;
        },
        [&](int i) { (*out)[i] = offline::internal::SolveAt(*S_, ws_, *s[i], warm[i], &(*W)[i]); },
        [&](int src, bm::packed_iarchive& ar) {
          QpChunkResult r;
          ar >> r;
          for (std::size_t k = 0; k < r.index.size(); ++k) {
            (*out)[r.index[k]] = static_cast<QpOutcome>(r.outcome[k]);
            (*W)[r.index[k]] = std::move(r.W[k]);
          }
          worker_counters_[src] = r.counters;
          return static_cast<long>(r.index.size());
        });
  }

  void ComputeRegions(const std::vector<const std::vector<int>*>& W, const std::vector<const Eigen::VectorXd*>& s,
                      Clock::time_point deadline, std::vector<RegionResult>* out) override {
    out->assign(W.size(), RegionResult());
    Dispatch(
        static_cast<int>(W.size()), deadline, kRegion,
        [&](int b, int e, bm::packed_oarchive& ar) {
          RegionChunk c;
          for (int i = b; i < e; ++i) {
            c.index.push_back(i);
            c.W.push_back(*W[i]);
            c.s.push_back(*s[i]);
          }
          ar << c;
        },
        [&](int i) { offline::internal::ComputeRegionItem(*S_, *o_, ws_, *W[i], *s[i], &(*out)[i]); },
        [&](int src, bm::packed_iarchive& ar) {
          RegionChunkResult r;
          ar >> r;
          for (std::size_t k = 0; k < r.index.size(); ++k) {
            stats_->regions_remote += r.results[k].ok;
            (*out)[r.index[k]] = std::move(r.results[k]);
          }
          worker_counters_[src] = r.counters;
          return static_cast<long>(r.index.size());
        });
  }

  void AddCounters(offline::MpqpSummary* sum) override {
    Counters total = Counters::Of(ws_);
    for (int r = 1; r < world_.size(); ++r) {
      total.qp += worker_counters_[r].qp;
      total.lp += worker_counters_[r].lp;
      total.redundant += worker_counters_[r].redundant;
      total.ray += worker_counters_[r].ray;
      total.inconsistent += worker_counters_[r].inconsistent;
    }
    sum->qp_solves += total.qp;
    sum->lp_solves += total.lp;
    sum->lp_redundant += total.redundant;
    sum->ray_facets += total.ray;
    sum->inconsistent_regions += total.inconsistent;
  }

  void Finish() {
    for (int r = 1; r < world_.size(); ++r) world_.send(r, kEndProblem);
  }

 private:
  void Sent(std::size_t bytes) {
    ++stats_->messages_sent;
    stats_->bytes_sent += static_cast<double>(bytes);
  }

  // Items [0, count) in chunks: every worker holds up to two chunks (so it
  // has the next one while its result travels), the master works on single
  // items itself and tops a worker up when a result comes back (guided
  // chunks: a quarter of the remainder per rank, at most max_chunk). Chunks
  // go out with isend (a rendezvous would wait for a busy worker); the
  // archive lives in the rank's slot until the next send to that rank.
  // No chunk is handed out after `deadline`; its items stay undone.
  template <class Pack, class Local, class Unpack>
  void Dispatch(int count, Clock::time_point deadline, int tag, Pack&& pack, Local&& local, Unpack&& unpack) {
    constexpr int kDepth = 2;
    const int ranks = world_.size();
    int next = 0, busy = 0;
    struct Slot {
      std::unique_ptr<bm::packed_oarchive> archive;
      bm::request request;
      bool pending = false;
    };
    std::vector<std::vector<Slot>> slots(ranks);
    for (auto& rs : slots) rs.resize(kDepth);
    std::vector<int> in_flight(ranks, 0), oldest(ranks, 0);
    auto chunk = [&] {
      const int left = count - next;
      return std::max(1, std::min(dist_.max_chunk, left / (4 * ranks)));
    };
    auto send_chunk = [&](int dest) {
      if (next >= count || Clock::now() > deadline || in_flight[dest] >= kDepth) return false;
      const int e = std::min(count, next + chunk());
      const auto t = Clock::now();
      Slot& sl = slots[dest][(oldest[dest] + in_flight[dest]) % kDepth];
      if (sl.pending) sl.request.wait();  // long done: its result has come back
      sl.archive = std::make_unique<bm::packed_oarchive>(world_);
      pack(next, e, *sl.archive);
      sl.request = world_.isend(dest, tag, *sl.archive);
      sl.pending = true;
      Sent(sl.archive->size());
      stats_->send_seconds += Seconds(t);
      next = e;
      ++busy;
      ++in_flight[dest];
      return true;
    };
    auto receive = [&](bool block) {
      boost::optional<bm::status> st;
      const auto tp = Clock::now();
      for (int idle = 0;; ++idle) {
        st = world_.iprobe(bm::any_source, kResult);
        if (st || !block) break;
        if (idle > 100) std::this_thread::yield();
      }
      (block ? stats_->wait_seconds : stats_->probe_seconds) += Seconds(tp);
      if (!st) return false;
      const auto t = Clock::now();
      const int src = st->source();
      bm::packed_iarchive in(world_);
      world_.recv(src, kResult, in);
      ++stats_->messages_received;
      stats_->bytes_received += static_cast<double>(in.size());
      stats_->items_remote += unpack(src, in);
      --busy;
      --in_flight[src];
      oldest[src] = (oldest[src] + 1) % kDepth;  // results come back in send order
      stats_->receive_seconds += Seconds(t);
      send_chunk(src);
      return true;
    };
    for (int d = 0; d < kDepth; ++d)
      for (int r = 1; r < ranks; ++r) send_chunk(r);
    for (;;) {
      while (busy > 0 && receive(false)) {
      }
      if (next < count && Clock::now() <= deadline) {
        local(next++);
        ++stats_->items_local;
        continue;
      }
      if (busy == 0) break;
      receive(true);
    }
    for (auto& rs : slots)
      for (Slot& sl : rs)
        if (sl.pending) sl.request.wait();
  }

  const bm::communicator& world_;
  const MpqpProblem& problem_;
  DistributedOptions dist_;
  CommStats* stats_;
  const Scaled* S_ = nullptr;
  const MpqpOptions* o_ = nullptr;
  Workspace ws_;
  std::vector<Counters> worker_counters_;
};

// ---- checkpoints --------------------------------------------------------

constexpr const char* kCheckpointMagic = "empc-mpqp-checkpoint";
constexpr int kCheckpointVersion = 3;

// On disk a checkpoint is a fixed frame around the Boost archive, so that a
// damaged or foreign file is rejected before any of it is deserialised (a
// garbage length field would otherwise ask for an absurd allocation):
//   "EMPCCKPT" | u32 version | u64 payload bytes | u64 FNV-1a(payload) | payload
constexpr char kFrameMagic[8] = {'E', 'M', 'P', 'C', 'C', 'K', 'P', 'T'};
constexpr std::size_t kFrameBytes = 8 + 4 + 8 + 8;

template <class T>
void PutRaw(std::string& out, T v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof v);
}
template <class T>
T GetRaw(const std::string& in, std::size_t at) {
  T v;
  std::memcpy(&v, in.data() + at, sizeof v);
  return v;
}

// FNV-1a of the serialised problem and result-shaping options: a checkpoint
// only resumes the problem it was written for.
std::uint64_t Fingerprint(const MpqpProblem& problem, const MpqpOptions& options) {
  std::ostringstream os;
  {
    boost::archive::binary_oarchive ar(os, boost::archive::no_header);
    MpqpProblem p = problem;
    MpqpOptions o = options;
    ar << p << o;
  }
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : os.str()) h = (h ^ c) * 1099511628211ull;
  return h;
}

// The state as written: hash sets as sorted vectors (same state, same bytes).
struct CheckpointFile {
  std::string magic = kCheckpointMagic;
  int version = kCheckpointVersion;
  std::uint64_t fingerprint = 0;
  std::vector<std::string> visited, lowdim;
  template <class Ar>
  void serialize(Ar& ar, unsigned) {
    ar & magic & version & fingerprint & visited & lowdim;
  }
};

class CheckpointWriter final : public offline::internal::MpqpCheckpointSink {
 public:
  CheckpointWriter(std::string path, double interval, std::uint64_t fingerprint, CommStats* stats)
      : path_(std::move(path)), interval_(interval), fingerprint_(fingerprint), stats_(stats) {}

  void Save(const MpqpState& st, bool final) override {
    if (!final && Seconds(last_) < interval_) return;
    const auto t = Clock::now();
    CheckpointFile head;
    head.fingerprint = fingerprint_;
    head.visited.assign(st.visited.begin(), st.visited.end());
    head.lowdim.assign(st.lowdim.begin(), st.lowdim.end());
    std::sort(head.visited.begin(), head.visited.end());
    std::sort(head.lowdim.begin(), head.lowdim.end());
    // Written next to the target, then renamed over it: a reader (or a
    // re-run after a crash) sees the old or the new file, never a torn one.
    std::ostringstream os(std::ios::binary);
    {
      boost::archive::binary_oarchive ar(os);
      ar << head << st.tasks << st.regions << st.region_bytes << st.summary;
    }
    const std::string payload = os.str();
    std::string file(kFrameMagic, sizeof kFrameMagic);
    PutRaw<std::uint32_t>(file, kCheckpointVersion);
    PutRaw<std::uint64_t>(file, payload.size());
    PutRaw<std::uint64_t>(file, regions::Fnv1a64(payload.data(), payload.size()));
    file += payload;
    try {
      regions::WriteFileAtomically(path_, file);
    } catch (const regions::TableFileError& e) {
      throw std::runtime_error(std::string("checkpoint: ") + e.what());
    }
    last_ = Clock::now();
    ++stats_->checkpoints_written;
    stats_->checkpoint_seconds += Seconds(t);
  }

 private:
  std::string path_;
  double interval_;
  std::uint64_t fingerprint_;
  CommStats* stats_;
  Clock::time_point last_ = Clock::now();
};

// Loads `path` into *st; false when it does not exist.
bool LoadCheckpoint(const std::string& path, std::uint64_t fingerprint, const MpqpProblem& problem,
                    MpqpState* st) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw std::runtime_error("checkpoint '" + path + "': cannot read");
  if (file.size() < kFrameBytes || std::memcmp(file.data(), kFrameMagic, sizeof kFrameMagic) != 0)
    throw std::runtime_error("checkpoint '" + path + "': not an empc mp-QP checkpoint");
  if (GetRaw<std::uint32_t>(file, 8) != static_cast<std::uint32_t>(kCheckpointVersion))
    throw std::runtime_error("checkpoint '" + path + "': format version " +
                             std::to_string(GetRaw<std::uint32_t>(file, 8)) + ", expected " +
                             std::to_string(kCheckpointVersion));
  if (GetRaw<std::uint64_t>(file, 12) != file.size() - kFrameBytes ||
      GetRaw<std::uint64_t>(file, 20) != regions::Fnv1a64(file.data() + kFrameBytes, file.size() - kFrameBytes))
    throw std::runtime_error("checkpoint '" + path + "': corrupt or truncated (size or checksum)");
  std::istringstream is(file.substr(kFrameBytes), std::ios::binary);
  CheckpointFile head;
  try {
    boost::archive::binary_iarchive ar(is);
    ar >> head;
    if (head.magic != kCheckpointMagic || head.version != kCheckpointVersion)
      throw std::runtime_error("checkpoint '" + path + "': not an empc mp-QP checkpoint (version " +
                               std::to_string(kCheckpointVersion) + ")");
    if (head.fingerprint != fingerprint)
      throw std::runtime_error("checkpoint '" + path +
                               "': written for a different problem or tolerances (remove it to start afresh)");
    ar >> st->tasks >> st->regions >> st->region_bytes >> st->summary;
  } catch (const boost::archive::archive_exception& e) {
    throw std::runtime_error("checkpoint '" + path + "': corrupt or truncated (" + e.what() + ")");
  } catch (const std::bad_alloc&) {
    throw std::runtime_error("checkpoint '" + path + "': corrupt or truncated (impossible sizes)");
  } catch (const std::length_error&) {
    throw std::runtime_error("checkpoint '" + path + "': corrupt or truncated (impossible sizes)");
  }
  // Structural checks of everything the solver indexes with (the fingerprint
  // matched, so only a damaged file fails them).
  const int m = problem.num_constraints(), pf = problem.num_parameters(), n = problem.num_variables();
  int p = 0;
  for (int i = 0; i < pf; ++i) p += problem.theta_ub(i) > problem.theta_lb(i);
  const std::size_t key_bytes = static_cast<std::size_t>((m + 63) / 64) * 8;
  auto bad = [&](const char* what) {
    return std::runtime_error("checkpoint '" + path + "': corrupt (" + what + ")");
  };
  for (const auto& R : st->regions) {
    if (!std::is_sorted(R.W.begin(), R.W.end()) || (!R.W.empty() && (R.W.front() < 0 || R.W.back() >= m)))
      throw bad("active set");
    if (R.G.cols() != p || R.h.size() != R.G.rows() || static_cast<Eigen::Index>(R.kind.size()) != R.G.rows() ||
        R.xc.size() != p || R.K.rows() != n || R.K.cols() != pf)
      throw bad("region sizes");
  }
  const long nr = static_cast<long>(st->regions.size());
  for (const auto& t : st->tasks) {
    if (t.parent < -1 || t.parent >= nr || t.attempt < 0 || t.s.size() != p) throw bad("frontier task");
    if (t.parent >= 0 && (t.step.point.size() != p || t.step.normal.size() != p || t.step.row < -1 ||
                          t.step.row >= st->regions[t.parent].G.rows()))
      throw bad("frontier step");
  }
  for (const auto* keys : {&head.visited, &head.lowdim})
    for (const std::string& k : *keys)
      if (k.size() != key_bytes) throw bad("active-set key");
  st->visited.insert(head.visited.begin(), head.visited.end());
  st->lowdim.insert(head.lowdim.begin(), head.lowdim.end());
  st->started = true;
  return true;
}

}  // namespace

MpqpSolution SolveDistributed(const bm::communicator& world, const MpqpProblem& problem,
                              const MpqpOptions& options, const DistributedOptions& dist, CommStats* stats) {
  if (world.rank() != 0) throw std::logic_error("SolveDistributed: call on rank 0 only");
  if (!(dist.checkpoint_seconds >= 0)) throw std::invalid_argument("checkpoint_seconds must be >= 0");
  if (dist.max_chunk < 1) throw std::invalid_argument("max_chunk must be >= 1");
  CommStats local;
  if (!stats) stats = &local;
  *stats = CommStats();
  stats->ranks = world.size();
  if (std::string e = problem.Validate(); !e.empty()) throw std::invalid_argument(e);
  MpqpState state;
  std::unique_ptr<CheckpointWriter> writer;
  if (!dist.checkpoint.empty()) {
    const std::uint64_t fp = Fingerprint(problem, options);
    if (dist.resume && LoadCheckpoint(dist.checkpoint, fp, problem, &state)) {
      stats->resumed = true;
      stats->resumed_regions = static_cast<long>(state.regions.size());
    }
    writer = std::make_unique<CheckpointWriter>(dist.checkpoint, dist.checkpoint_seconds, fp, stats);
  }
  MpiExecutor executor(world, problem, dist, stats);
  struct EndGuard {  // workers leave the problem whatever happens
    MpiExecutor& e;
    bool started = false;
    ~EndGuard() {
      if (started) e.Finish();
    }
  } guard{executor};
  // Start() broadcasts the problem; the guard ends it even when the solver throws.
  guard.started = true;
  MpqpSolution sol = offline::internal::SolveMpqpWith(problem, options, executor, &state, writer.get());
  stats->comm_seconds = stats->send_seconds + stats->receive_seconds + stats->probe_seconds;
  return sol;
}

void ServeWorkers(const bm::communicator& world) {
  for (;;) {
    bm::packed_iarchive in(world);
    const bm::status st = WaitFromMaster(world, in);
    switch (st.tag()) {
      case kQuit:
        return;
      case kProblem:
        if (!ServeProblem(world, in)) return;
        break;
      case kJobSet:
        if (!ServeJobs(world, in)) return;
        break;
      case kEndProblem:  // the master failed before sending its problem
        break;
      default:
        throw std::runtime_error("empc-mpi worker: unexpected message tag " + std::to_string(st.tag()));
    }
  }
}

void ReleaseWorkers(const bm::communicator& world) {
  for (int r = 1; r < world.size(); ++r) world.send(r, kQuit);
}

}  // namespace empc::mpi
