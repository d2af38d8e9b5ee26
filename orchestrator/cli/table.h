#pragma once
// Printing query results for people (aligned columns) or programs (CSV).
#include <ostream>
#include <string>

#include "orchestrator/store/results_store.h"

namespace triax::cli {

void print_table(const QueryResult& result, bool csv);
void write_csv(const QueryResult& result, std::ostream& out);

/// A time for people: "42 s", "17 min", "3.5 h".
std::string duration_text(double seconds);

}  // namespace triax::cli
