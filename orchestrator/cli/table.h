#pragma once
// Printing query results for people (aligned columns) or programs (CSV).
#include <ostream>

#include "orchestrator/store/results_store.h"

namespace triax::cli {

void print_table(const QueryResult& result, bool csv);
void write_csv(const QueryResult& result, std::ostream& out);

}  // namespace triax::cli
