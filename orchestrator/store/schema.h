#pragma once
// The tables of a results database (docs/database.md documents every column) and its version.
#include "orchestrator/store/sqlite_connection.h"

namespace triax {

/// Version of the schema this build writes. Bump it, and add the migration from the previous one to
/// create_or_upgrade_schema, whenever a table or column changes.
inline constexpr int kSchemaVersion = 2;

/// The version recorded in the database: 0 for an empty file. Throws StoreError for a SQLite file
/// that is not a results database (tables but no schema_version).
int stored_schema_version(const sqlite::Connection& connection);

/// Throws StoreError when `version` is newer than this build understands.
void require_known_schema_version(const sqlite::Connection& connection, int version);

/// Creates every table and index that does not exist yet and records kSchemaVersion, in one
/// transaction; on a database already at kSchemaVersion it changes nothing.
void create_or_upgrade_schema(sqlite::Connection& connection);

}  // namespace triax
