#pragma once
// `triax study merge`: the shards of a study's cluster runs folded into its database
// (docs/cluster.md). A shard still being written is left for a later merge; a finished one is
// copied to a private folder first, so that its own file is never written from here.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "orchestrator/cluster/slurm.h"
#include "orchestrator/store/results_store.h"

namespace triax::cluster {

/// What became of one shard.
struct ShardOutcome {
  std::filesystem::path shard;
  bool folded = false;  ///< false: left alone (see why)
  std::string why;      ///< why it was left alone
  ShardFold fold;       ///< what folding it changed
};

struct MergeReport {
  std::vector<ShardOutcome> shards;
  ShardFold total;
};

/// Whether the job of `share` in `submission` may still write its shard.
using LivenessCheck = std::function<bool(const std::filesystem::path& submission, const std::string& share)>;

/// Folds every shard under `cluster` that `live` does not report live into `study`, each in its
/// own transaction: submissions in order, in each the preparations' shards first, then by name.
MergeReport merge_shards(ResultsStore& study, const std::filesystem::path& cluster, const LivenessCheck& live);

/// Liveness from Slurm: a share is live while its job (or array task) is in the queue, waiting up
/// to `completing_wait_seconds` for one that is COMPLETING. Where squeue cannot answer, a share is
/// live while its progress file says running and changed within `stale_seconds`.
LivenessCheck slurm_liveness(double completing_wait_seconds = 120.0, double stale_seconds = 60.0);

}  // namespace triax::cluster
