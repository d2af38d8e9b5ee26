#pragma once
// A small binary container for restartable state: named records of trivially copyable elements.
//
// Layout (little-endian, the build's own floating-point format):
//   header   "TRIAXCKP" (8 bytes) · format version u32 · CRC-32 of the content u32 · content bytes u64
//   content  record count u64, then per record:
//            name length u32 · name · element size u32 · element count u64 · count × size bytes
// commit() writes path + ".tmp", fsyncs it, renames it over path and fsyncs the directory, so a
// kill or a crash at any moment leaves the old checkpoint or the new one, never a torn file.
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace triax {

static_assert(std::endian::native == std::endian::little, "checkpoint files are little-endian");

inline constexpr char kCheckpointMagic[8] = {'T', 'R', 'I', 'A', 'X', 'C', 'K', 'P'};
inline constexpr std::uint32_t kCheckpointFormatVersion = 1;

/// A checkpoint that cannot be written or read; the message names the file and the reason.
class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), as zlib's crc32.
std::uint32_t crc32(const void* data, std::size_t size, std::uint32_t previous = 0);

class CheckpointWriter {
 public:
  /// Adds a record of `size` raw bytes (element size 1). Names are unique within a checkpoint.
  void put_bytes(std::string_view name, const void* data, std::size_t size) { add(name, data, 1, size); }

  template <class T>
  void put(std::string_view name, const std::vector<T>& values) {
    static_assert(std::is_trivially_copyable_v<T>, "checkpoint records hold trivially copyable elements");
    add(name, values.data(), sizeof(T), values.size());
  }

  template <class T>
  void put_value(std::string_view name, const T& value) {
    static_assert(std::is_trivially_copyable_v<T>, "checkpoint records hold trivially copyable elements");
    add(name, &value, sizeof(T), 1);
  }

  void put_string(std::string_view name, std::string_view text) { add(name, text.data(), 1, text.size()); }

  /// Writes every record to `path`, atomically (see the file comment). The writer stays usable:
  /// committing again writes the same records.
  void commit(const std::filesystem::path& path) const;

 private:
  struct Record {
    std::string name;
    std::uint32_t element_size;
    std::uint64_t count;
    std::vector<std::byte> bytes;
  };

  void add(std::string_view name, const void* data, std::size_t element_size, std::size_t count);
  [[nodiscard]] std::vector<std::byte> serialise() const;

  std::vector<Record> records_;
};

class CheckpointReader {
 public:
  /// Reads and verifies the whole file (magic, format version, length, CRC); throws
  /// CheckpointError naming the file and what is wrong.
  explicit CheckpointReader(const std::filesystem::path& path);

  [[nodiscard]] bool has(std::string_view name) const { return records_.find(name) != records_.end(); }
  /// Record names, sorted.
  [[nodiscard]] std::vector<std::string> names() const;

  template <class T>
  [[nodiscard]] std::vector<T> get(std::string_view name) const {
    static_assert(std::is_trivially_copyable_v<T>, "checkpoint records hold trivially copyable elements");
    const Record& record = find(name, sizeof(T));
    std::vector<T> values(record.count);
    if (record.count > 0) std::memcpy(values.data(), content_.data() + record.offset, record.count * sizeof(T));
    return values;
  }

  template <class T>
  [[nodiscard]] T get_value(std::string_view name) const {
    static_assert(std::is_trivially_copyable_v<T>, "checkpoint records hold trivially copyable elements");
    const Record& record = find(name, sizeof(T));
    if (record.count != 1) throw_not_single(name, record.count);
    T value;
    std::memcpy(&value, content_.data() + record.offset, sizeof(T));
    return value;
  }

  [[nodiscard]] std::string get_string(std::string_view name) const;

  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  struct Record {
    std::uint32_t element_size;
    std::uint64_t count;
    std::size_t offset;  ///< of the first element in content_
  };

  /// The record `name`, checked to hold elements of `element_size` bytes.
  [[nodiscard]] const Record& find(std::string_view name, std::size_t element_size) const;
  [[noreturn]] void throw_not_single(std::string_view name, std::uint64_t count) const;

  std::filesystem::path path_;
  std::vector<std::byte> content_;
  std::map<std::string, Record, std::less<>> records_;
};

}  // namespace triax
