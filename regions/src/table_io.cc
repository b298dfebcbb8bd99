// SPDX-License-Identifier: MIT
#include "empc/regions/table_io.h"

#include <unistd.h>

#include <boost/archive/binary_iarchive.hpp>
#include <boost/archive/binary_oarchive.hpp>
#include <boost/archive/text_iarchive.hpp>
#include <boost/archive/text_oarchive.hpp>
#include <boost/archive/xml_iarchive.hpp>
#include <boost/archive/xml_oarchive.hpp>
#include <boost/serialization/array_wrapper.hpp>
#include <boost/serialization/nvp.hpp>
#include <boost/serialization/split_free.hpp>
#include <boost/serialization/version.hpp>
#include <atomic>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <type_traits>

namespace empc::regions {
namespace {

constexpr char kMagic[8] = {'E', 'M', 'P', 'C', 'T', 'B', 'L', '\0'};
constexpr std::size_t kHeaderSize = 32;

// Bound on element counts read from a payload: no vector can hold more
// elements than the payload has bytes. Set around every load.
thread_local std::uint64_t g_load_limit = 0;

// Vectors and strings go through these helpers so that a corrupted count
// is rejected before anything is allocated.
template <class Archive, class T>
void SaveVector(Archive& ar, const char* name, const std::vector<T>& v) {
  const std::uint64_t n = v.size();
  ar << boost::serialization::make_nvp((std::string(name) + "_size").c_str(), n);
  if (n) ar << boost::serialization::make_nvp(name, boost::serialization::make_array(v.data(), n));
}

template <class Archive, class T>
void LoadVector(Archive& ar, const char* name, std::vector<T>& v) {
  std::uint64_t n = 0;
  ar >> boost::serialization::make_nvp((std::string(name) + "_size").c_str(), n);
  if (n > g_load_limit)
    throw TableFileError(TableFileError::Kind::kCorrupt,
                         std::string("table payload: implausible size of ") + name);
  v.resize(static_cast<std::size_t>(n));
  if (n) ar >> boost::serialization::make_nvp(name, boost::serialization::make_array(v.data(), n));
}

template <class Archive>
void SaveString(Archive& ar, const char* name, const std::string& s) {
  SaveVector(ar, name, std::vector<char>(s.begin(), s.end()));
}

template <class Archive>
void LoadString(Archive& ar, const char* name, std::string& s) {
  std::vector<char> v;
  LoadVector(ar, name, v);
  s.assign(v.begin(), v.end());
}

// One function describes each type for both directions.
template <class Archive>
struct Io {
  Archive& ar;
  static constexpr bool kLoading = Archive::is_loading::value;
  template <class T>
  void Vec(const char* name, std::vector<T>& v) {
    if constexpr (kLoading) LoadVector(ar, name, v); else SaveVector(ar, name, v);
  }
  void Str(const char* name, std::string& s) {
    if constexpr (kLoading) LoadString(ar, name, s); else SaveString(ar, name, s);
  }
  template <class T>
  void Val(const char* name, T& v) {
    ar& boost::serialization::make_nvp(name, v);
  }
  // A bool is written as a bool (1 byte in binary, "0"/"1" in text and XML)
  // but read into an integer: Boost's binary load of a bool byte other than
  // 0/1 is undefined behaviour (found by fuzz/table_loader_fuzzer).
  void Flag(const char* name, bool& v) {
    if constexpr (kLoading) {
      using Raw = std::conditional_t<std::is_same_v<Archive, boost::archive::binary_iarchive>,
                                     std::uint8_t, unsigned>;
      Raw raw = 0;
      ar >> boost::serialization::make_nvp(name, raw);
      if (raw > 1)
        throw TableFileError(TableFileError::Kind::kCorrupt,
                             std::string("table payload: flag ") + name + " is neither 0 nor 1");
      v = raw == 1;
    } else {
      ar << boost::serialization::make_nvp(name, v);
    }
  }
};

template <class Archive>
void Describe(Io<Archive>& io, ParametricQp& q) {
  io.Val("num_variables", q.num_variables);
  io.Val("num_constraints", q.num_constraints);
  io.Val("num_parameters", q.num_parameters);
  io.Vec("H", q.H);
  io.Vec("f", q.f);
  io.Vec("F", q.F);
  io.Vec("A", q.A);
  io.Vec("lb", q.lb);
  io.Vec("ub", q.ub);
  io.Vec("L", q.L);
  io.Vec("U", q.U);
  io.Vec("soft", q.soft);
}

template <class Archive>
void Describe(Io<Archive>& io, ControllerData& d) {
  io.Str("scenario", d.scenario);
  io.Val("num_states", d.num_states);
  io.Val("num_inputs", d.num_inputs);
  io.Val("num_outputs", d.num_outputs);
  io.Val("horizon", d.horizon);
  io.Val("sampling_time", d.sampling_time);
  io.Vec("x_e", d.x_e);
  io.Vec("u_e", d.u_e);
  io.Vec("y_e", d.y_e);
  io.Vec("u_min", d.u_min);
  io.Vec("u_max", d.u_max);
  io.Vec("y_min", d.y_min);
  io.Vec("y_max", d.y_max);
  io.Vec("sigma0", d.sigma0);
  io.Vec("Q", d.Q);
  io.Vec("R", d.R);
  io.Vec("P", d.P);
  Describe(io, d.qp);
}

// Table class versions: 1, then 2 adds the lead rows at the end, 3 their
// lower ends. A later version adds fields under `if (version >= 4)` so that
// older files keep loading.
template <class Archive>
void Describe(Io<Archive>& io, Table& t, unsigned version) {
  io.Str("scenario", t.scenario);
  io.Str("tool_version", t.tool_version);
  io.Str("build_info", t.build_info);
  io.Flag("is_mpc", t.is_mpc);
  Describe(io, t.controller);
  io.Val("parameter_dim", t.parameter_dim);
  io.Vec("domain_lb", t.domain_lb);
  io.Vec("domain_ub", t.domain_ub);
  io.Flag("complete", t.complete);
  io.Vec("halfspace_normal", t.halfspace_normal);
  io.Vec("halfspace_offset", t.halfspace_offset);
  io.Vec("region_begin", t.region_begin);
  io.Vec("region_halfspace", t.region_halfspace);
  io.Vec("region_law", t.region_law);
  io.Vec("active_begin", t.active_begin);
  io.Vec("active_row", t.active_row);
  io.Val("law_dim", t.law_dim);
  io.Flag("full_optimiser", t.full_optimiser);
  io.Vec("law_gain", t.law_gain);
  io.Vec("law_offset", t.law_offset);
  io.Vec("tree_normal", t.tree_normal);
  io.Vec("tree_offset", t.tree_offset);
  io.Vec("tree_left", t.tree_left);
  io.Vec("tree_right", t.tree_right);
  io.Vec("leaf_begin", t.leaf_begin);
  io.Vec("leaf_region", t.leaf_region);
  io.Val("tree_depth", t.tree_depth);
  io.Val("membership_tolerance", t.membership_tolerance);
  if (version >= 2) {
    io.Vec("lead_begin", t.lead_begin);
    io.Vec("lead_halfspace", t.lead_halfspace);
  }
  if (version >= 3) io.Vec("lead_lower", t.lead_lower);
}

constexpr unsigned kArchiveFlags = boost::archive::no_header | boost::archive::no_codecvt;

template <class OArchive>
std::string Write(const Table& t) {
  std::ostringstream os(std::ios::binary);
  {
    OArchive ar(os, kArchiveFlags);
    Io<OArchive> io{ar};
    Describe(io, const_cast<Table&>(t), kTableFormatVersion);
  }
  return os.str();
}

// Boost 1.74's xml_iarchive checks each end tag against the expected name
// with name[tag.size()], reading past the name when the file's tag is longer
// (ASan global-buffer-overflow inside libboost_serialization, found by
// fuzz/table_loader_fuzzer). The check is skipped; sizes, order and
// Table::Validate() still reject a payload that does not fit.
template <class IArchive>
constexpr unsigned kLoadFlags =
    kArchiveFlags |
    (std::is_same_v<IArchive, boost::archive::xml_iarchive> ? boost::archive::no_xml_tag_checking : 0u);

template <class IArchive>
Table Read(const std::string& payload, unsigned version) {
  std::istringstream is(payload, std::ios::binary);
  IArchive ar(is, kLoadFlags<IArchive>);
  Io<IArchive> io{ar};
  Table t;
  Describe(io, t, version);
  return t;
}

void PutU32(std::string& s, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void PutU64(std::string& s, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
std::uint64_t GetLe(const std::string& s, std::size_t at, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i)
    v |= static_cast<std::uint64_t>(static_cast<unsigned char>(s[at + i])) << (8 * i);
  return v;
}

}  // namespace

const char* ToString(TableFileError::Kind k) noexcept {
  switch (k) {
    case TableFileError::Kind::kIo: return "io";
    case TableFileError::Kind::kNotATable: return "not_a_table";
    case TableFileError::Kind::kVersion: return "version";
    case TableFileError::Kind::kTruncated: return "truncated";
    case TableFileError::Kind::kChecksum: return "checksum";
    case TableFileError::Kind::kCorrupt: return "corrupt";
  }
  return "unknown";
}

std::uint64_t Fnv1a64(const void* data, std::size_t size) {
  const auto* p = static_cast<const unsigned char*>(data);
  std::uint64_t h = 1469598103934665603ull;
  for (std::size_t i = 0; i < size; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

std::string SerializeTable(const Table& t, ArchiveKind kind) {
  if (auto why = t.Validate(); !why.empty())
    throw TableFileError(TableFileError::Kind::kCorrupt, "refusing to save an invalid table: " + why);
  std::string payload;
  switch (kind) {
    case ArchiveKind::kBinary: payload = Write<boost::archive::binary_oarchive>(t); break;
    case ArchiveKind::kXml: payload = Write<boost::archive::xml_oarchive>(t); break;
    case ArchiveKind::kText: payload = Write<boost::archive::text_oarchive>(t); break;
  }
  std::string out(kMagic, kMagic + 8);
  PutU32(out, kTableFormatVersion);
  PutU32(out, static_cast<std::uint32_t>(kind));
  PutU64(out, payload.size());
  PutU64(out, Fnv1a64(payload.data(), payload.size()));
  out += payload;
  return out;
}

Table DeserializePayload(const std::string& payload, ArchiveKind kind, std::uint32_t version) {
  g_load_limit = payload.size();
  Table t;
  try {
    switch (kind) {
      case ArchiveKind::kBinary: t = Read<boost::archive::binary_iarchive>(payload, version); break;
      case ArchiveKind::kXml: t = Read<boost::archive::xml_iarchive>(payload, version); break;
      case ArchiveKind::kText: t = Read<boost::archive::text_iarchive>(payload, version); break;
      default: throw TableFileError(TableFileError::Kind::kCorrupt, "unknown archive kind");
    }
  } catch (const TableFileError&) {
    throw;
  } catch (const std::exception& e) {
    throw TableFileError(TableFileError::Kind::kCorrupt,
                         std::string("table payload does not deserialise: ") + e.what());
  }
  if (auto why = t.Validate(); !why.empty())
    throw TableFileError(TableFileError::Kind::kCorrupt, "table payload is inconsistent: " + why);
  return t;
}

Table DeserializeTable(const std::string& bytes, const std::string& origin) {
  using K = TableFileError::Kind;
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kMagic, 8) != 0)
    throw TableFileError(K::kNotATable, origin + ": not an empc table (bad magic)");
  if (bytes.size() < kHeaderSize) throw TableFileError(K::kTruncated, origin + ": truncated header");
  const std::uint32_t version = static_cast<std::uint32_t>(GetLe(bytes, 8, 4));
  if (version == 0 || version > kTableFormatVersion)
    throw TableFileError(K::kVersion, origin + ": table format version " + std::to_string(version) +
                                          " is not supported (this build reads 1.." +
                                          std::to_string(kTableFormatVersion) + ")");
  const std::uint32_t kind = static_cast<std::uint32_t>(GetLe(bytes, 12, 4));
  if (kind > 2) throw TableFileError(K::kCorrupt, origin + ": unknown archive kind");
  const std::uint64_t size = GetLe(bytes, 16, 8), checksum = GetLe(bytes, 24, 8);
  if (bytes.size() - kHeaderSize < size)
    throw TableFileError(K::kTruncated, origin + ": truncated (" +
                                            std::to_string(bytes.size() - kHeaderSize) + " of " +
                                            std::to_string(size) + " payload bytes)");
  if (bytes.size() - kHeaderSize > size)
    throw TableFileError(K::kCorrupt, origin + ": trailing bytes after the payload");
  if (Fnv1a64(bytes.data() + kHeaderSize, size) != checksum)
    throw TableFileError(K::kChecksum, origin + ": payload checksum mismatch (corrupted file)");
  try {
    return DeserializePayload(bytes.substr(kHeaderSize), static_cast<ArchiveKind>(kind), version);
  } catch (const TableFileError& e) {
    throw TableFileError(e.kind, origin + ": " + e.what());
  }
}

void WriteFileAtomically(const std::string& path, const std::string& bytes) {
  static std::atomic<unsigned long> counter{0};  // unique per thread of this process
  const std::string tmp =
      path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw TableFileError(TableFileError::Kind::kIo, "cannot write " + tmp);
  bool ok = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  ok = std::fflush(f) == 0 && ok;
  ok = ::fsync(::fileno(f)) == 0 && ok;
  ok = std::fclose(f) == 0 && ok;
  if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw TableFileError(TableFileError::Kind::kIo, "failed writing " + path);
  }
}

void SaveTable(const Table& t, const std::string& path, ArchiveKind kind) {
  WriteFileAtomically(path, SerializeTable(t, kind));
}

Table LoadTable(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw TableFileError(TableFileError::Kind::kIo, "cannot open table '" + path + "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw TableFileError(TableFileError::Kind::kIo, "cannot read table '" + path + "'");
  return DeserializeTable(ss.str(), path);
}

}  // namespace empc::regions
