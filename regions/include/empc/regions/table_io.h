// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Table files (empc::regions_io, Boost.Serialization).
///
/// Layout: a 32-byte header followed by the payload.
///   bytes 0-7    magic "EMPCTBL\0"
///   bytes 8-11   file format version (uint32, little endian) = class version of Table
///   bytes 12-15  archive kind (0 binary, 1 xml, 2 text)
///   bytes 16-23  payload size in bytes (uint64)
///   bytes 24-31  FNV-1a 64-bit checksum of the payload
/// The payload is a Boost archive of the Table (binary for deployment, XML or
/// text for inspection). Tables of older format versions load; newer ones are
/// rejected. Every failure is a TableFileError with a kind; a table that loads
/// has passed Table::Validate().

#include <cstdint>
#include <stdexcept>
#include <string>

#include "empc/regions/table.h"

namespace empc::regions {

enum class ArchiveKind : std::uint32_t { kBinary = 0, kXml = 1, kText = 2 };

struct TableFileError : std::runtime_error {
  enum class Kind {
    kIo,          ///< cannot open / read / write the file
    kNotATable,   ///< wrong magic: a foreign file
    kVersion,     ///< format version newer than this build supports (or 0)
    kTruncated,   ///< shorter than its header says
    kChecksum,    ///< payload checksum mismatch
    kCorrupt      ///< payload does not deserialise or fails validation
  };
  TableFileError(Kind k, const std::string& what) : std::runtime_error(what), kind(k) {}
  Kind kind;
};
const char* ToString(TableFileError::Kind k) noexcept;

/// Serialises to bytes (header + payload).
std::string SerializeTable(const Table& t, ArchiveKind kind = ArchiveKind::kBinary);
/// Parses bytes; throws TableFileError.
Table DeserializeTable(const std::string& bytes, const std::string& origin = "table");
/// Deserialises a bare payload (no header); for the fuzzer and tests.
Table DeserializePayload(const std::string& payload, ArchiveKind kind, std::uint32_t version);

/// Writes bytes to PATH atomically: to a unique PATH.tmp.<pid>.<n>, fsync,
/// rename onto PATH, so a reader (or a re-run after a crash) sees the old or
/// the new file, never a torn one. Throws TableFileError (kIo).
void WriteFileAtomically(const std::string& path, const std::string& bytes);

/// SerializeTable + WriteFileAtomically.
void SaveTable(const Table& t, const std::string& path, ArchiveKind kind = ArchiveKind::kBinary);
Table LoadTable(const std::string& path);

/// FNV-1a 64 of a byte range.
std::uint64_t Fnv1a64(const void* data, std::size_t size);

}  // namespace empc::regions
