#include "engine/io/checkpoint_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <fstream>
#include <system_error>

#include <fmt/format.h>

namespace triax {
namespace {

// magic · version u32 · CRC u32 · content length u64
constexpr std::size_t kHeaderSize = sizeof(kCheckpointMagic) + 4 + 4 + 8;

constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> table{};
  for (std::uint32_t n = 0; n < 256; ++n) {
    std::uint32_t c = n;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    table[n] = c;
  }
  return table;
}
constexpr std::array<std::uint32_t, 256> kCrcTable = make_crc_table();

void append_bytes(std::vector<std::byte>& out, const void* data, std::size_t size) {
  if (size == 0) return;
  const std::size_t at = out.size();
  out.resize(at + size);
  std::memcpy(out.data() + at, data, size);
}

template <class T>
void append(std::vector<std::byte>& out, const T& value) {
  append_bytes(out, &value, sizeof(T));
}

std::string system_reason() { return std::generic_category().message(errno); }

/// Closes a POSIX descriptor on every path out of a scope.
class FileDescriptor {
 public:
  explicit FileDescriptor(int fd) : fd_(fd) {}
  ~FileDescriptor() {
    if (fd_ >= 0) ::close(fd_);
  }
  FileDescriptor(const FileDescriptor&) = delete;
  FileDescriptor& operator=(const FileDescriptor&) = delete;
  [[nodiscard]] int get() const { return fd_; }
  /// Closes now, reporting failure (a deferred write error can surface here).
  bool close() {
    const int fd = fd_;
    fd_ = -1;
    return ::close(fd) == 0;
  }

 private:
  int fd_;
};

void write_all(int fd, const std::vector<std::byte>& bytes, const std::filesystem::path& path) {
  std::size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw CheckpointError(fmt::format("checkpoint {}: cannot write: {}", path.string(), system_reason()));
    written += static_cast<std::size_t>(n);
  }
}

/// Reads a fixed-size field of the content, or throws naming the file and the record.
class ContentCursor {
 public:
  ContentCursor(const std::vector<std::byte>& content, const std::filesystem::path& path)
      : content_(content), path_(path) {}

  template <class T>
  T take(std::string_view what) {
    require(sizeof(T), what);
    T value;
    std::memcpy(&value, content_.data() + offset_, sizeof(T));
    offset_ += sizeof(T);
    return value;
  }
  void skip(std::uint64_t size, std::string_view what) {
    require(size, what);
    offset_ += size;
  }
  [[nodiscard]] std::size_t offset() const { return offset_; }
  [[nodiscard]] bool at_end() const { return offset_ == content_.size(); }

 private:
  void require(std::uint64_t size, std::string_view what) const {
    if (size > content_.size() - offset_)
      throw CheckpointError(
          fmt::format("checkpoint {}: corrupt: {} runs past the end of the content", path_.string(), what));
  }
  const std::vector<std::byte>& content_;
  const std::filesystem::path& path_;
  std::size_t offset_ = 0;
};

}  // namespace

std::uint32_t crc32(const void* data, std::size_t size, std::uint32_t previous) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  std::uint32_t c = ~previous;
  for (std::size_t k = 0; k < size; ++k) c = kCrcTable[(c ^ bytes[k]) & 0xFFu] ^ (c >> 8);
  return ~c;
}

// ---- writing ------------------------------------------------------------------------------------

void CheckpointWriter::add(std::string_view name, const void* data, std::size_t element_size, std::size_t count) {
  if (name.empty()) throw std::invalid_argument("checkpoint record names must not be empty");
  for (const Record& record : records_)
    if (record.name == name) throw std::invalid_argument(fmt::format("checkpoint record \"{}\" is put twice", name));
  Record record{std::string(name), static_cast<std::uint32_t>(element_size), count, {}};
  const auto* bytes = static_cast<const std::byte*>(data);
  record.bytes.assign(bytes, bytes + element_size * count);
  records_.push_back(std::move(record));
}

std::vector<std::byte> CheckpointWriter::serialise() const {
  std::vector<std::byte> content;
  append(content, static_cast<std::uint64_t>(records_.size()));
  for (const Record& record : records_) {
    append(content, static_cast<std::uint32_t>(record.name.size()));
    append_bytes(content, record.name.data(), record.name.size());
    append(content, record.element_size);
    append(content, record.count);
    append_bytes(content, record.bytes.data(), record.bytes.size());
  }
  std::vector<std::byte> file;
  file.reserve(kHeaderSize + content.size());
  append_bytes(file, kCheckpointMagic, sizeof(kCheckpointMagic));
  append(file, kCheckpointFormatVersion);
  append(file, crc32(content.data(), content.size()));
  append(file, static_cast<std::uint64_t>(content.size()));
  append_bytes(file, content.data(), content.size());
  return file;
}

void CheckpointWriter::commit(const std::filesystem::path& path) const {
  const std::vector<std::byte> file = serialise();
  const std::filesystem::path temporary = path.string() + ".tmp";
  const auto fail = [&](std::string_view what) {
    const std::string reason = system_reason();
    ::unlink(temporary.c_str());
    throw CheckpointError(fmt::format("checkpoint {}: {}: {}", path.string(), what, reason));
  };
  {
    FileDescriptor out(::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
    if (out.get() < 0) {
      throw CheckpointError(
          fmt::format("checkpoint {}: cannot create {}: {}", path.string(), temporary.string(), system_reason()));
    }
    try {
      write_all(out.get(), file, temporary);
    } catch (...) {
      ::unlink(temporary.c_str());
      throw;
    }
    if (::fsync(out.get()) != 0) fail("cannot flush the new checkpoint to disk");
    if (!out.close()) fail("cannot close the new checkpoint");
  }
  if (::rename(temporary.c_str(), path.c_str()) != 0) fail("cannot move the new checkpoint into place");
  // The rename is durable only once the directory entry is on disk.
  std::filesystem::path directory = path.parent_path();
  if (directory.empty()) directory = ".";
  FileDescriptor folder(::open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (folder.get() < 0 || ::fsync(folder.get()) != 0) {
    throw CheckpointError(fmt::format("checkpoint {}: written, but cannot flush its directory {}: {}", path.string(),
                                      directory.string(), system_reason()));
  }
}

// ---- reading ------------------------------------------------------------------------------------

CheckpointReader::CheckpointReader(const std::filesystem::path& path) : path_(path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw CheckpointError(fmt::format("checkpoint {}: cannot open: {}", path.string(), system_reason()));
  std::vector<char> file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw CheckpointError(fmt::format("checkpoint {}: cannot read: {}", path.string(), system_reason()));

  const std::size_t magic_bytes = std::min(file.size(), sizeof(kCheckpointMagic));
  if (std::memcmp(file.data(), kCheckpointMagic, magic_bytes) != 0 || file.empty()) {
    throw CheckpointError(
        fmt::format("checkpoint {}: not a Triax checkpoint (it does not start with \"TRIAXCKP\")", path.string()));
  }
  if (file.size() < kHeaderSize) {
    throw CheckpointError(fmt::format("checkpoint {}: truncated: {} bytes, shorter than the {}-byte header",
                                      path.string(), file.size(), kHeaderSize));
  }
  std::uint32_t version = 0, stored_crc = 0;
  std::uint64_t content_size = 0;
  std::memcpy(&version, file.data() + 8, 4);
  std::memcpy(&stored_crc, file.data() + 12, 4);
  std::memcpy(&content_size, file.data() + 16, 8);
  if (version != kCheckpointFormatVersion) {
    throw CheckpointError(fmt::format("checkpoint {}: format version {}, but this build reads version {}",
                                      path.string(), version, kCheckpointFormatVersion));
  }
  const std::uint64_t found = file.size() - kHeaderSize;
  if (found < content_size) {
    throw CheckpointError(
        fmt::format("checkpoint {}: truncated: the header announces {} bytes of content, the file "
                    "holds {}",
                    path.string(), content_size, found));
  }
  if (found > content_size) {
    throw CheckpointError(fmt::format("checkpoint {}: corrupt: {} bytes after the announced {} bytes of content",
                                      path.string(), found - content_size, content_size));
  }
  const auto* begin = reinterpret_cast<const std::byte*>(file.data()) + kHeaderSize;
  content_.assign(begin, begin + content_size);
  const std::uint32_t computed_crc = crc32(content_.data(), content_.size());
  if (computed_crc != stored_crc) {
    throw CheckpointError(fmt::format("checkpoint {}: corrupt: CRC-32 of the content is {:08x}, the header says {:08x}",
                                      path.string(), computed_crc, stored_crc));
  }

  ContentCursor cursor(content_, path_);
  const auto count = cursor.take<std::uint64_t>("the record count");
  for (std::uint64_t k = 0; k < count; ++k) {
    const std::string what = fmt::format("record {}", k);
    const auto name_size = cursor.take<std::uint32_t>(what);
    const std::size_t name_offset = cursor.offset();
    cursor.skip(name_size, what);
    std::string name(reinterpret_cast<const char*>(content_.data() + name_offset), name_size);
    Record record{};
    record.element_size = cursor.take<std::uint32_t>(name);
    record.count = cursor.take<std::uint64_t>(name);
    record.offset = cursor.offset();
    if (record.element_size != 0 && record.count > content_.size() / record.element_size)
      throw CheckpointError(
          fmt::format("checkpoint {}: corrupt: record \"{}\" runs past the end", path.string(), name));
    cursor.skip(record.count * record.element_size, name);
    if (!records_.emplace(std::move(name), record).second)
      throw CheckpointError(fmt::format("checkpoint {}: corrupt: a record name appears twice", path.string()));
  }
  if (!cursor.at_end())
    throw CheckpointError(fmt::format("checkpoint {}: corrupt: bytes after the last record", path.string()));
}

std::vector<std::string> CheckpointReader::names() const {
  std::vector<std::string> out;
  for (const auto& [name, record] : records_) out.push_back(name);
  return out;
}

const CheckpointReader::Record& CheckpointReader::find(std::string_view name, std::size_t element_size) const {
  const auto it = records_.find(name);
  if (it == records_.end()) throw CheckpointError(fmt::format("checkpoint {}: no record \"{}\"", path_.string(), name));
  if (it->second.element_size != element_size) {
    throw CheckpointError(fmt::format("checkpoint {}: record \"{}\" holds elements of {} bytes, read as {} bytes",
                                      path_.string(), name, it->second.element_size, element_size));
  }
  return it->second;
}

void CheckpointReader::throw_not_single(std::string_view name, std::uint64_t count) const {
  throw CheckpointError(
      fmt::format("checkpoint {}: record \"{}\" holds {} elements, read as one value", path_.string(), name, count));
}

std::string CheckpointReader::get_string(std::string_view name) const {
  const Record& record = find(name, 1);
  return std::string(reinterpret_cast<const char*>(content_.data() + record.offset), record.count);
}

}  // namespace triax
