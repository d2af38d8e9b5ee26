#pragma once
// The ```sql blocks of a page of docs/, in order: the queries a test runs as the page gives them.
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace triax {

inline std::vector<std::string> documented_queries(const std::string& page) {
  std::ifstream in(std::filesystem::path(TRIAX_SOURCE_DIR) / "docs" / page);
  std::vector<std::string> queries;
  std::string current;
  bool inside = false;
  for (std::string line; std::getline(in, line);) {
    if (!inside && line == "```sql")
      inside = true, current.clear();
    else if (inside && line == "```")
      inside = false, queries.push_back(current);
    else if (inside)
      current += line + "\n";
  }
  return queries;
}

}  // namespace triax
