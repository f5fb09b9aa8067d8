// Chow-Liu learning by dense Prim with on-the-fly co-occurrence rows; see chow_liu.h.
#include "core/chow_liu.h"

#include <algorithm>
#include <barrier>
#include <cmath>
#include <limits>
#include <string>
#include <thread>

namespace fabloc {
namespace {

// x log x tables over integer counts, so the weight of a pair costs four lookups.
struct EntropyTables {
  EntropyTables(uint32_t n, double smoothing) : joint(n + 1), marginal(n + 1) {
    for (uint32_t c = 0; c <= n; ++c) {
      double j = c + smoothing, m = c + 2.0 * smoothing;
      joint[c] = j * std::log(j);
      marginal[c] = m * std::log(m);
    }
  }
  std::vector<double> joint;     // (c + a) log (c + a)
  std::vector<double> marginal;  // (c + 2a) log (c + 2a)
};

int ResolveThreads(int threads) {
  if (threads > 0) return threads;
  return std::max(1u, std::thread::hardware_concurrency());
}

}  // namespace

double MutualInformation(double n11, double na, double nb, double n, double smoothing) {
  const double a = smoothing, z = n + 4.0 * a;
  const double cells[2][2] = {{n - na - nb + n11 + a, nb - n11 + a}, {na - n11 + a, n11 + a}};
  const double pa[2] = {(n - na + 2.0 * a) / z, (na + 2.0 * a) / z};
  const double pb[2] = {(n - nb + 2.0 * a) / z, (nb + 2.0 * a) / z};
  double mi = 0.0;
  for (int x = 0; x < 2; ++x) {
    for (int y = 0; y < 2; ++y) {
      double p = cells[x][y] / z;
      mi += p * std::log(p / (pa[x] * pb[y]));
    }
  }
  return mi;
}

StatusOr<ChowLiuTree> LearnChowLiuTree(const std::vector<std::vector<uint32_t>>& samples,
                                       uint32_t num_features, const ChowLiuOptions& options) {
  if (samples.empty()) return Status::InvalidArgument("Chow-Liu training needs at least one sample");
  if (!(options.smoothing > 0.0)) return Status::InvalidArgument("Chow-Liu smoothing must be positive");
  const uint32_t n = static_cast<uint32_t>(samples.size());
  const double a = options.smoothing, z = n + 4.0 * a;

  std::vector<uint32_t> count(num_features, 0);
  for (size_t s = 0; s < samples.size(); ++s) {
    const auto& sample = samples[s];
    for (size_t k = 0; k < sample.size(); ++k) {
      uint32_t f = sample[k];
      if (f >= num_features || (k > 0 && sample[k - 1] >= f)) {
        return Status::InvalidArgument("Chow-Liu sample " + std::to_string(s) +
                                       ": features must be ascending and below " +
                                       std::to_string(num_features));
      }
      ++count[f];
    }
  }

  ChowLiuTree tree;
  tree.num_samples = n;
  tree.parent.assign(num_features, -1);
  tree.marginal.resize(num_features);
  for (uint32_t f = 0; f < num_features; ++f) tree.marginal[f] = (count[f] + 2.0 * a) / z;
  tree.given_parent_off = tree.marginal;
  tree.given_parent_on = tree.marginal;

  // Compact ids for the features that vary; samples re-expressed in them; postings per feature.
  std::vector<int32_t> compact(num_features, -1);
  std::vector<uint32_t> varying;
  for (uint32_t f = 0; f < num_features; ++f) {
    if (count[f] > 0 && count[f] < n) {
      compact[f] = static_cast<int32_t>(varying.size());
      varying.push_back(f);
    }
  }
  const uint32_t v_count = static_cast<uint32_t>(varying.size());
  if (v_count < 2) return tree;

  std::vector<std::vector<uint32_t>> sample_vars(n);
  std::vector<std::vector<uint32_t>> postings(v_count);
  for (uint32_t s = 0; s < n; ++s) {
    for (uint32_t f : samples[s]) {
      if (compact[f] >= 0) {
        sample_vars[s].push_back(static_cast<uint32_t>(compact[f]));
        postings[compact[f]].push_back(s);
      }
    }
  }
  std::vector<uint32_t> var_count(v_count);
  std::vector<double> var_entropy_term(v_count);
  EntropyTables tables(n, a);
  for (uint32_t v = 0; v < v_count; ++v) {
    var_count[v] = count[varying[v]];
    var_entropy_term[v] = tables.marginal[var_count[v]] + tables.marginal[n - var_count[v]];
  }

  // Prim: key[v] = best weight (mutual information times z, minus constants) to the tree so far.
  const double kNone = -std::numeric_limits<double>::infinity();
  std::vector<double> key(v_count, kNone);
  std::vector<int32_t> best_parent(v_count, -1);
  std::vector<uint8_t> in_tree(v_count, 0);
  std::vector<uint32_t> row(v_count, 0);
  const int threads = std::min<int>(ResolveThreads(options.threads), 8);

  uint32_t current = 0;
  in_tree[0] = 1;
  uint32_t cu = 0;
  double cu_term = 0.0;
  // Updates the keys of [begin, end) against `current` and finds the heaviest among them.
  auto update = [&](uint32_t begin, uint32_t end, uint32_t* best_v, double* best_key) {
    *best_v = UINT32_MAX;
    *best_key = kNone;
    for (uint32_t v = begin; v < end; ++v) {
      if (in_tree[v]) continue;
      const uint32_t n11 = row[v], cv = var_count[v];
      double w = tables.joint[n11] + tables.joint[cu - n11] + tables.joint[cv - n11] +
                 tables.joint[n - cu - cv + n11] - cu_term - var_entropy_term[v];
      if (w > key[v]) {
        key[v] = w;
        best_parent[v] = static_cast<int32_t>(current);
      }
      if (key[v] > *best_key) {
        *best_key = key[v];
        *best_v = v;
      }
    }
  };
  // With several threads, each Prim step splits the variables into fixed chunks. The workers live
  // for the whole tree and meet the main thread at a barrier before and after every step (starting
  // threads per step cost one start per feature); the chunks and the reduction do not depend on
  // timing, so the tree is the same bit for bit.
  const bool parallel = threads > 1 && v_count >= 4096;
  const uint32_t chunk = (v_count + threads - 1) / threads;
  std::vector<uint32_t> part_v(threads);
  std::vector<double> part_key(threads);
  bool finished = false;
  std::barrier step_barrier(parallel ? threads : 1);
  std::vector<std::thread> pool;
  if (parallel) {
    for (int t = 1; t < threads; ++t) {
      const uint32_t begin = std::min(v_count, t * chunk), end = std::min(v_count, (t + 1) * chunk);
      pool.emplace_back([&, t, begin, end] {
        while (true) {
          step_barrier.arrive_and_wait();
          if (finished) return;
          update(begin, end, &part_v[t], &part_key[t]);
          step_barrier.arrive_and_wait();
        }
      });
    }
  }
  for (uint32_t step = 1; step < v_count; ++step) {
    for (uint32_t s : postings[current]) {
      for (uint32_t v : sample_vars[s]) ++row[v];
    }
    cu = var_count[current];
    cu_term = var_entropy_term[current];
    uint32_t next = UINT32_MAX;
    double next_key = kNone;
    if (parallel) {
      step_barrier.arrive_and_wait();
      update(0, std::min(v_count, chunk), &part_v[0], &part_key[0]);
      step_barrier.arrive_and_wait();
      for (int t = 0; t < threads; ++t) {
        if (part_v[t] != UINT32_MAX && (next == UINT32_MAX || part_key[t] > next_key ||
                                        (part_key[t] == next_key && part_v[t] < next))) {
          next = part_v[t];
          next_key = part_key[t];
        }
      }
    } else {
      update(0, v_count, &next, &next_key);
    }
    for (uint32_t s : postings[current]) {
      for (uint32_t v : sample_vars[s]) row[v] = 0;
    }
    in_tree[next] = 1;
    current = next;
  }
  if (parallel) {
    finished = true;
    step_barrier.arrive_and_wait();
    for (std::thread& worker : pool) worker.join();
  }

  // Conditional tables from the joint counts of each edge.
  std::vector<uint32_t> mark(n, 0);
  for (uint32_t v = 1; v < v_count; ++v) {
    const uint32_t child = varying[v], parent = varying[best_parent[v]];
    for (uint32_t s : postings[best_parent[v]]) mark[s] = v;
    uint32_t n11 = 0;
    for (uint32_t s : postings[v]) n11 += (mark[s] == v);
    const double cp = count[parent], cc = count[child];
    tree.parent[child] = static_cast<int32_t>(parent);
    tree.given_parent_on[child] = (n11 + a) / (cp + 2.0 * a);
    tree.given_parent_off[child] = (cc - n11 + a) / (n - cp + 2.0 * a);
    ++tree.num_edges;
  }
  return tree;
}

}  // namespace fabloc
