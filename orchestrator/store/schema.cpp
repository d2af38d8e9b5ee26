#include "orchestrator/store/schema.h"

#include <fmt/format.h>

namespace triax {
namespace {

// The schema of a new file (version 1 with the columns version 2 added). Units are in
// docs/database.md; CHECKs keep the states a scheduler relies on.
constexpr const char* kSchemaVersion1 = R"sql(
CREATE TABLE IF NOT EXISTS schema_version (
  version    INTEGER NOT NULL PRIMARY KEY,
  applied_at TEXT    NOT NULL
);

CREATE TABLE IF NOT EXISTS nodes (
  key             TEXT    NOT NULL PRIMARY KEY,
  kind            TEXT    NOT NULL CHECK (kind IN ('preparation', 'case', 'analysis')),
  study           TEXT    NOT NULL,
  label           TEXT    NOT NULL DEFAULT '',
  parameters_json TEXT    NOT NULL DEFAULT '{}',
  -- deferred: a study's nodes can be inserted in any order within its transaction
  depends_on      TEXT    REFERENCES nodes (key) DEFERRABLE INITIALLY DEFERRED,
  status          TEXT    NOT NULL DEFAULT 'pending'
                          CHECK (status IN ('pending', 'running', 'done', 'failed')),
  attempts        INTEGER NOT NULL DEFAULT 0 CHECK (attempts >= 0),
  failure         TEXT,
  lease_owner     TEXT,
  lease_expires   REAL,
  started_at      TEXT,
  finished_at     TEXT,
  wall_seconds    REAL,
  output_path     TEXT,
  checkpoint_path TEXT,
  -- a running node, and only a running node, has a holder
  CHECK ((status = 'running') = (lease_owner IS NOT NULL AND lease_expires IS NOT NULL))
);
CREATE INDEX IF NOT EXISTS nodes_by_status ON nodes (status);

CREATE TABLE IF NOT EXISTS studies (
  name            TEXT NOT NULL PRIMARY KEY,
  definition_path TEXT NOT NULL,
  definition_text TEXT NOT NULL,
  created_at      TEXT NOT NULL
);

CREATE TABLE IF NOT EXISTS study_nodes (
  study    TEXT    NOT NULL REFERENCES studies (name) ON DELETE CASCADE,
  key      TEXT    NOT NULL REFERENCES nodes (key),
  position INTEGER NOT NULL,
  PRIMARY KEY (study, key)
);
CREATE INDEX IF NOT EXISTS study_nodes_by_key ON study_nodes (key);

CREATE TABLE IF NOT EXISTS cases (
  key                   TEXT    NOT NULL PRIMARY KEY REFERENCES nodes (key),
  density               TEXT    NOT NULL,
  confining_pressure_pa REAL    NOT NULL,
  bond_strength_j_m2    REAL    NOT NULL,
  seed                  INTEGER NOT NULL,
  particle_count        INTEGER NOT NULL,
  fidelity              TEXT    NOT NULL,
  shear_strain_rate     REAL    NOT NULL,
  code_version          TEXT    NOT NULL,
  build_type            TEXT    NOT NULL,
  host                  TEXT    NOT NULL,
  started_at            TEXT,
  finished_at           TEXT
);
CREATE INDEX IF NOT EXISTS cases_by_parameters ON cases (density, bond_strength_j_m2, confining_pressure_pa);

-- Measured reals are nullable: SQLite stores a NaN as NULL, and a NaN must not cost a finished case.
CREATE TABLE IF NOT EXISTS case_summaries (
  key                       TEXT    NOT NULL PRIMARY KEY REFERENCES cases (key) ON DELETE CASCADE,
  void_ratio_start_of_shear REAL,
  bonds_created             INTEGER NOT NULL,
  bonds_broken              INTEGER NOT NULL,
  bonds_broken_before_peak  INTEGER NOT NULL,
  bonds_broken_after_peak   INTEGER NOT NULL,
  peak_q_pa                 REAL,
  peak_sigma1_pa            REAL,
  peak_sigma3_pa            REAL,
  peak_p_pa                 REAL,
  peak_axial_strain         REAL,
  critical_p_pa             REAL,
  critical_q_pa             REAL,
  critical_void_ratio       REAL,
  critical_q_slope_pa       REAL,
  critical_e_slope          REAL,
  total_steps               INTEGER NOT NULL,
  stage_seconds_json        TEXT    NOT NULL,
  prepared_void_ratio       REAL,
  prepared_contacts         INTEGER,
  preparation_generation_friction REAL,
  preparation_gas_velocity  REAL,
  preparation_trim_friction REAL,
  preparation_steps         INTEGER,
  preparation_trim_steps    INTEGER
);

CREATE TABLE IF NOT EXISTS case_curves (
  key               TEXT    NOT NULL REFERENCES cases (key) ON DELETE CASCADE,
  row               INTEGER NOT NULL,
  axial_strain      REAL,
  volumetric_strain REAL,
  p_pa              REAL,
  q_pa              REAL,
  void_ratio        REAL,
  bonds_intact      INTEGER NOT NULL,
  contacts          INTEGER NOT NULL,
  coordination      REAL,
  PRIMARY KEY (key, row)
);

CREATE TABLE IF NOT EXISTS fits (
  id             INTEGER NOT NULL PRIMARY KEY,
  study          TEXT    NOT NULL REFERENCES studies (name) ON DELETE CASCADE,
  fit_kind       TEXT    NOT NULL,
  density        TEXT    NOT NULL,
  bond_strength  REAL,
  parameter      TEXT    NOT NULL,
  value          REAL,
  standard_error REAL,
  r_squared      REAL,
  n              INTEGER,
  details_json   TEXT    NOT NULL DEFAULT '{}'
);
CREATE INDEX IF NOT EXISTS fits_by_kind ON fits (study, fit_kind);

CREATE TABLE IF NOT EXISTS correlations (
  id                INTEGER NOT NULL PRIMARY KEY,
  study             TEXT    NOT NULL REFERENCES studies (name) ON DELETE CASCADE,
  kind              TEXT    NOT NULL,
  density           TEXT    NOT NULL,
  form              TEXT    NOT NULL,
  coefficients_json TEXT    NOT NULL DEFAULT '{}',
  quality_json      TEXT    NOT NULL DEFAULT '{}',
  chosen            INTEGER NOT NULL DEFAULT 0 CHECK (chosen IN (0, 1))
);
CREATE INDEX IF NOT EXISTS correlations_by_kind ON correlations (study, kind);
)sql";

// Tables added within version 1: created on every writable open, so that a database made before
// them gains them (additive only: no existing table or column changes).
constexpr const char* kAdditiveTables = R"sql(
-- What a case raised: the run's warnings (study NULL) and the analysis' validity verdicts (study
-- set, written by `triax fit`). `invalidates` = 1: the quantities of `affects` are not used.
CREATE TABLE IF NOT EXISTS case_warnings (
  key         TEXT    NOT NULL REFERENCES nodes (key),  -- a case, or the preparation it started from
  study       TEXT,
  source      TEXT    NOT NULL CHECK (source IN ('run', 'analysis')),
  stage       TEXT    NOT NULL DEFAULT '',
  affects     TEXT    NOT NULL CHECK (affects IN ('peak', 'critical_state', 'shear', 'preparation')),
  rule        TEXT    NOT NULL,
  invalidates INTEGER NOT NULL DEFAULT 0 CHECK (invalidates IN (0, 1)),
  message     TEXT    NOT NULL
);
CREATE INDEX IF NOT EXISTS case_warnings_by_key ON case_warnings (key);

-- One row per case of each study: its name and study beside its parameters and results, every
-- column named with its unit (docs/database.md).
CREATE VIEW IF NOT EXISTS case_overview AS
SELECT m.study, n.label AS case_name, c.key, c.density, c.confining_pressure_pa, c.bond_strength_j_m2, c.seed,
       c.particle_count, c.fidelity, c.shear_strain_rate AS shear_strain_rate_per_s,
       s.void_ratio_start_of_shear, s.bonds_created, s.bonds_broken, s.peak_q_pa, s.peak_sigma1_pa,
       s.peak_sigma3_pa, s.peak_p_pa, s.peak_axial_strain, s.critical_p_pa, s.critical_q_pa,
       s.critical_void_ratio, s.critical_q_slope_pa, s.critical_e_slope, s.total_steps,
       n.wall_seconds AS wall_s, n.output_path, n.parameters_json
FROM study_nodes m JOIN nodes n ON n.key = m.key JOIN cases c ON c.key = m.key
LEFT JOIN case_summaries s ON s.key = m.key;
)sql";

// Version 2: what the preparation found (docs/database.md), added to a version-1 database.
constexpr const char* kSchemaVersion2Columns = R"sql(
ALTER TABLE case_summaries ADD COLUMN prepared_void_ratio REAL;
ALTER TABLE case_summaries ADD COLUMN prepared_contacts INTEGER;
ALTER TABLE case_summaries ADD COLUMN preparation_generation_friction REAL;
ALTER TABLE case_summaries ADD COLUMN preparation_gas_velocity REAL;
ALTER TABLE case_summaries ADD COLUMN preparation_trim_friction REAL;
ALTER TABLE case_summaries ADD COLUMN preparation_steps INTEGER;
ALTER TABLE case_summaries ADD COLUMN preparation_trim_steps INTEGER;
)sql";

}  // namespace

int stored_schema_version(const sqlite::Connection& connection) {
  const bool has_version_table =
      connection.scalar_text("SELECT 1 FROM sqlite_schema WHERE type = 'table' AND name = 'schema_version'")
          .has_value();
  if (!has_version_table) {
    const std::string tables =
        connection.scalar_text("SELECT count(*) FROM sqlite_schema WHERE type = 'table'").value_or("0");
    if (tables != "0")
      throw StoreError(connection.path(),
                       "not a triax results database: it has tables but no schema_version table; "
                       "pick another file name for the results");
    return 0;
  }
  return std::stoi(connection.scalar_text("SELECT coalesce(max(version), 0) FROM schema_version").value_or("0"));
}

void require_known_schema_version(const sqlite::Connection& connection, int version) {
  if (version > kSchemaVersion)
    throw StoreError(connection.path(),
                     fmt::format("the results database has schema version {}, newer than the version {} this triax "
                                 "understands; use the triax that wrote it (or a newer one)",
                                 version, kSchemaVersion));
}

void create_or_upgrade_schema(sqlite::Connection& connection) {
  sqlite::Transaction transaction(connection);
  // Read again under the write lock: another process may have created or upgraded it meanwhile.
  const int version = stored_schema_version(connection);
  require_known_schema_version(connection, version);
  if (version == kSchemaVersion) {
    const bool has_additive_tables =
        connection.scalar_text("SELECT 1 FROM sqlite_schema WHERE type = 'view' AND name = 'case_overview'")
            .has_value();
    if (has_additive_tables) return;  // the destructor ends the (empty) transaction
    connection.execute(kAdditiveTables);
    transaction.commit();
    return;
  }
  if (version == 1)
    connection.execute(kSchemaVersion2Columns);
  else
    connection.execute(kSchemaVersion1);
  connection.execute(kAdditiveTables);
  connection.execute(
      fmt::format("INSERT INTO schema_version (version, applied_at) VALUES ({}, strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))",
                  kSchemaVersion));
  transaction.commit();
}

}  // namespace triax
