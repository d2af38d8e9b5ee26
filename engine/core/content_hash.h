#pragma once
// Content hashing for the cache: SHA-256 (FIPS 180-4) written out here, and the key of a stage
// node, which is the hash of what the node computes, never of what it is called.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace triax {

/// Incremental SHA-256: update() any number of times, then digest() once.
class Sha256 {
 public:
  using Digest = std::array<std::uint8_t, 32>;

  Sha256();
  void update(std::string_view bytes);
  /// The hash of everything given to update(); the object must not be updated afterwards.
  [[nodiscard]] Digest digest();

 private:
  void compress(const std::uint8_t* block);

  std::array<std::uint32_t, 8> state_;
  std::array<std::uint8_t, 64> pending_{};  ///< bytes not yet compressed
  std::size_t pending_size_ = 0;
  std::uint64_t total_bytes_ = 0;
};

/// Lower-case hex of SHA-256(`bytes`), 64 characters.
std::string sha256_hex(std::string_view bytes);

/// Lower-case hex of `digest`.
std::string to_hex(const Sha256::Digest& digest);

/// The cache key of a stage node: hex SHA-256 of `kind` + "\n" + `canonical_text`. The canonical
/// text carries kModelVersion, so a model change changes every key.
std::string node_key(std::string_view kind, std::string_view canonical_text);

}  // namespace triax
