#pragma once
// Printing query results for people (aligned columns) or programs (CSV).
#include <ostream>
#include <string>

#include "orchestrator/format/duration_text.h"  // the durations printed beside the tables
#include "orchestrator/store/results_store.h"

namespace triax::cli {

void print_table(const QueryResult& result, bool csv);
void write_csv(const QueryResult& result, std::ostream& out);

}  // namespace triax::cli
