#pragma once
// Errors of the results database. Every message starts with the database file so that a person
// reading a log knows which study's results are concerned.
#include <filesystem>
#include <stdexcept>
#include <string>

namespace triax {

/// Anything the results database refuses or fails to do: what() is "<database path>: <what went
/// wrong>[: <SQLite's message>]".
class StoreError : public std::runtime_error {
 public:
  StoreError(const std::filesystem::path& database, const std::string& message)
      : std::runtime_error(database.string() + ": " + message), database_(database) {}
  [[nodiscard]] const std::filesystem::path& database() const { return database_; }

 private:
  std::filesystem::path database_;
};

/// A worker tried to finish or fail a node it no longer holds: its lease expired and another
/// worker claimed the node, or the node was reset. The worker's result is dropped; the node's
/// current holder is named in what().
class LeaseLost : public StoreError {
 public:
  using StoreError::StoreError;
};

}  // namespace triax
