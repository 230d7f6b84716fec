#pragma once
// The search for the best scene hypothesis X* (verify/scene.hpp), group by group: exhaustive enumeration
// (exact), greedy construction plus local search, or the genetic algorithm of the warehouse-picking system.
// All deterministic under the seed and anytime under an evaluation budget; an "evaluation" is the score of
// one new subset (incremental: only the cells of the hypotheses that changed are recomputed).
#include <cstdint>
#include <string>
#include <vector>

#include "verify/scene.hpp"

namespace hvs {

enum class SearchMethod { None, Exhaustive, Greedy, Genetic };
const char* search_name(SearchMethod m);                  ///< "none", "exhaustive", "greedy", "ga"
Result<SearchMethod> parse_search(const std::string& s);  ///< the inverse; the error lists the choices

struct SearchParams {
  /// Default, as measured in bench/README.md ("Scene search"): exact enumeration where it is cheap (below
  /// max_exhaustive_work), the GA beyond (optimal on 40 of 40 random 12-18-candidate scenes, median 9 ms;
  /// greedy + local search: 38 of 40, mean gap 0.06 %, 1 ms).
  SearchMethod method = SearchMethod::Exhaustive;
  int max_exhaustive = 24;                       ///< largest group enumerated exactly (2^n subsets)
  /// ... and only while 2^n times the mean cell entries one flip recomputes stays below this (~0.1 s here,
  /// bench/README.md); heavily overlapping groups fall back earlier.
  double max_exhaustive_work = 3e7;
  SearchMethod fallback = SearchMethod::Genetic;  ///< for larger groups (bench/README.md: the gap of each)
  uint64_t max_evaluations = 2'000'000;          ///< per group: the anytime budget
  int ga_population = 32;
  double ga_crossover = 0.9;     ///< probability of uniform crossover (else the first parent is copied)
  double ga_mutation = -1;       ///< per-bit flip probability; -1: 1 / group size
  int ga_elite = 2;              ///< best individuals carried over unchanged
  int ga_stall_generations = 40; ///< stop after this many generations without improvement
  bool ga_seed_greedy = true;    ///< the greedy + local-search result is one of the first individuals
  uint64_t seed = 1;
  /// Threads that score each GA generation. 0: one per core where a generation recomputes enough cell entries
  /// to pay for starting them (5e5, ~1 ms here), else one. The result does not depend on it: a subset's score
  /// is exact whatever order the subsets are scored in. At most 256.
  int threads = 0;

  Status validate() const;
};

struct GroupStats {
  std::vector<int> members;  ///< hypothesis indices
  SearchMethod method = SearchMethod::None;
  uint64_t evaluations = 0;
  double seconds = 0;
  double score = 0;          ///< best bracket found for the group (frame pixels)
  bool exact = false;        ///< the optimum is proven (full enumeration)
};

struct SearchResult {
  std::vector<uint8_t> in;        ///< X*: in[h] != 0 for members
  double score = 0;               ///< Score(X*)
  SceneTerms terms;               ///< of X*
  std::vector<double> marginal;   ///< members: Score(X*) - Score(X* \ h); others: Score(X* + h) - Score(X*)
                                  ///< (-inf when adding h makes X* inconsistent or h is not a candidate)
  std::vector<GroupStats> groups;
  uint64_t evaluations = 0;
  double seconds = 0;
};

/// Searches every group of `problem` with `params.method` (None: every candidate is a member, the
/// collisions left in place; for comparison only).
Result<SearchResult> search_scene(const SceneProblem& problem, const SearchParams& params);

}  // namespace hvs
