#include "verify/search.hpp"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <unordered_map>

#include "core/parallel.hpp"
#include "verify/scene_eval.hpp"

namespace hvs {

const char* search_name(SearchMethod m) {
  switch (m) {
    case SearchMethod::None: return "none";
    case SearchMethod::Exhaustive: return "exhaustive";
    case SearchMethod::Greedy: return "greedy";
    case SearchMethod::Genetic: return "ga";
  }
  return "?";
}

Result<SearchMethod> parse_search(const std::string& s) {
  for (SearchMethod m : {SearchMethod::None, SearchMethod::Exhaustive, SearchMethod::Greedy, SearchMethod::Genetic})
    if (s == search_name(m)) return m;
  return Error{"unknown search '" + s + "' (choose none, exhaustive, greedy or ga)"};
}

Status SearchParams::validate() const {
  auto bad = [](const std::string& w) { return Status(Error{"SearchParams: " + w}); };
  if (max_exhaustive < 0 || max_exhaustive > 30)
    return bad("max_exhaustive must be in [0, 30] (got " + std::to_string(max_exhaustive) + ")");
  if (fallback == SearchMethod::Exhaustive || fallback == SearchMethod::None)
    return bad("fallback must be greedy or ga");
  if (max_evaluations < 1) return bad("max_evaluations must be >= 1");
  if (threads < 0 || threads > 256)  // each thread holds a copy of a group's state
    return bad("threads must be in [0, 256] (got " + std::to_string(threads) + ")");
  if (!(max_exhaustive_work > 0)) return bad("max_exhaustive_work must be > 0");
  if (ga_population < 4 || ga_population > 4096) return bad("ga_population must be in [4, 4096]");
  if (!(ga_crossover >= 0 && ga_crossover <= 1)) return bad("ga_crossover must be in [0, 1]");
  if (!(ga_mutation == -1 || (ga_mutation >= 0 && ga_mutation <= 1))) return bad("ga_mutation must be -1 or in [0, 1]");
  if (ga_elite < 0 || ga_elite >= ga_population) return bad("ga_elite must be in [0, ga_population)");
  if (ga_stall_generations < 1) return bad("ga_stall_generations must be >= 1");
  return {};
}

namespace {

constexpr double kEps = 1e-9;
constexpr double kNegInf = -std::numeric_limits<double>::infinity();
/// A GA generation is scored on several threads from this many cell entries recomputed (~1 ms here, 20 times the
/// cost of starting a thread); below it, on one. Either way the result is the same.
constexpr double kParallelGenerationEntries = 5e5;

/// Incrementally maintained score of one group's subset: flipping a member recomputes only its cells. The sums
/// are exact (detail::CellCounts; the floating costs are whole pixels), so value() is a function of the subset
/// alone, whatever the flips that reached it: copies of a state can score subsets in any order, on any thread.
class GroupState {
 public:
  GroupState(const SceneProblem& pb, const std::vector<int>& members, const std::vector<std::vector<int>>& cells_of,
             const std::vector<std::vector<int>>& supported_by_me)
      : pb_(pb), members_(members), cells_of_(cells_of), supports_(supported_by_me), in_(pb.hypotheses, 0) {
    counts_.assign(pb.cells.cells.size(), detail::CellCounts{});
  }

  double value() const { return detail::counts_value(pb_, total_) - pb_.params.floating_weight * floating_; }
  bool consistent() const { return collisions_ == 0; }
  bool member(int h) const { return in_[h] != 0; }
  const std::vector<uint8_t>& in() const { return in_; }
  int collisions_with(int h) const {
    int n = 0;
    for (int o : pb_.collides[h]) n += in_[o] != 0;
    return n;
  }

  const std::vector<int>& colliders_of(int h) const { return pb_.collides[h]; }

  /// Cell entries one flip of a member recomputes, on average over the group.
  double mean_entries_per_flip() const {
    double entries = 0;
    for (int h : members_)
      for (int c : cells_of_[h]) entries += pb_.cells.cells[c].count;
    return entries / static_cast<double>(std::max<size_t>(1, members_.size()));
  }

  void flip(int h) {
    const int delta = in_[h] ? -1 : 1;
    collisions_ += delta * collisions_with(h);
    // floating terms of h and of the floaters h may carry, before and after
    double before = pb_.floating[h] && in_[h] ? detail::floating_term(pb_, h, in_) : 0;
    for (int f : supports_[h])
      if (in_[f]) before += detail::floating_term(pb_, f, in_);
    in_[h] = !in_[h];
    double after = pb_.floating[h] && in_[h] ? detail::floating_term(pb_, h, in_) : 0;
    for (int f : supports_[h])
      if (in_[f]) after += detail::floating_term(pb_, f, in_);
    floating_ += after - before;
    detail::CellCounts change;  // a local: the compiler keeps it in registers
    for (int c : cells_of_[h]) {
      detail::CellCounts& v = counts_[c];
      const detail::CellCounts nv = detail::cell_counts(pb_, pb_.cells.cells[c], in_);
      change += nv;
      change -= v;
      v = nv;
    }
    total_ += change;
  }

  /// Gain of flipping h (the state is left unchanged); -inf when the flip makes the subset inconsistent.
  double gain(int h) {
    if (!in_[h] && collisions_with(h) > 0) return kNegInf;
    const double v0 = value();
    flip(h);
    const double v1 = value();
    flip(h);
    return v1 - v0;
  }

  /// Makes the subset equal to `target` (over the group's members, by position).
  void set(const std::vector<uint8_t>& target) {
    for (size_t k = 0; k < members_.size(); ++k)
      if ((in_[members_[k]] != 0) != (target[k] != 0)) flip(members_[k]);
  }
  std::vector<uint8_t> get() const {
    std::vector<uint8_t> out(members_.size());
    for (size_t k = 0; k < members_.size(); ++k) out[k] = in_[members_[k]];
    return out;
  }

 private:
  const SceneProblem& pb_;
  const std::vector<int>& members_;
  const std::vector<std::vector<int>>& cells_of_;
  const std::vector<std::vector<int>>& supports_;
  std::vector<uint8_t> in_;
  std::vector<detail::CellCounts> counts_;  // current terms of each cell (only the group's cells change)
  detail::CellCounts total_;
  double floating_ = 0;  // sum of whole-pixel costs: exact
  int collisions_ = 0;
};

struct Outcome {
  std::vector<uint8_t> best;  // by member position
  double score = 0;
  uint64_t evaluations = 0;
  bool exact = false;
};

Outcome exhaustive(GroupState& st, const std::vector<int>& members) {
  const int n = static_cast<int>(members.size());
  Outcome o;
  o.best.assign(n, 0);
  o.score = st.value();  // empty set
  uint64_t mask = 0, best_mask = 0;
  const uint64_t count = uint64_t{1} << n;
  for (uint64_t i = 1; i < count; ++i) {
    const int bit = std::countr_zero(i);  // Gray code: one member changes per step
    st.flip(members[bit]);
    mask ^= uint64_t{1} << bit;
    if (st.consistent() && st.value() > o.score + kEps * std::max(1.0, std::abs(o.score)))
      o.score = st.value(), best_mask = mask;
  }
  o.evaluations = count;
  o.exact = true;
  for (int k = 0; k < n; ++k) o.best[k] = (best_mask >> k) & 1u;
  st.set(o.best);
  return o;
}

/// Greedy additions, then best-improvement local search over add / remove / swap (add and drop the colliders).
Outcome greedy_local(GroupState& st, const std::vector<int>& members, uint64_t budget) {
  Outcome o;
  const int n = static_cast<int>(members.size());
  auto spent = [&] { return o.evaluations >= budget; };
  for (;;) {  // greedy
    double best = kEps;
    int pick = -1;
    for (int k = 0; k < n && !spent(); ++k) {
      if (st.member(members[k])) continue;
      const double g = st.gain(members[k]);
      ++o.evaluations;
      if (g > best) best = g, pick = k;
    }
    if (pick < 0) break;
    st.flip(members[pick]);
  }
  std::vector<int> colliders;
  for (;;) {  // local search
    double best = kEps;
    int pick = -1;
    for (int k = 0; k < n && !spent(); ++k) {
      const int h = members[k];
      if (st.member(h) || st.collisions_with(h) == 0) {
        const double g = st.gain(h);
        ++o.evaluations;
        if (g > best) best = g, pick = k;
        continue;
      }
      // swap: drop the members h collides with, add h
      const double v0 = st.value();
      colliders.clear();
      for (int c : st.colliders_of(h))
        if (st.member(c)) colliders.push_back(c);
      for (int c : colliders) st.flip(c);
      st.flip(h);
      const double g = st.value() - v0;
      st.flip(h);
      for (int c : colliders) st.flip(c);
      ++o.evaluations;
      if (g > best) best = g, pick = k;
    }
    if (pick < 0) break;
    const int h = members[pick];
    if (!st.member(h) && st.collisions_with(h) > 0) {
      colliders.clear();
      for (int c : st.colliders_of(h))
        if (st.member(c)) colliders.push_back(c);
      for (int c : colliders) st.flip(c);
    }
    st.flip(h);
  }
  o.best = st.get();
  o.score = st.value();
  return o;
}


/// The genetic algorithm: tournament selection, uniform crossover, bit-flip mutation, elitism; infeasible
/// children are repaired by dropping, from each colliding pair, the member that scores less on its own.
Outcome genetic(GroupState& st, const std::vector<int>& members, const SearchParams& p, const Outcome& seed_solution,
                const std::vector<double>& alone) {
  const int n = static_cast<int>(members.size());
  Outcome o;
  std::mt19937_64 rng(p.seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const double pm = p.ga_mutation < 0 ? 1.0 / std::max(1, n) : p.ga_mutation;
  std::vector<int> pos(st.in().size(), -1);
  for (int k = 0; k < n; ++k) pos[members[k]] = k;
  auto repair = [&](std::vector<uint8_t>& x) {
    for (int k = 0; k < n; ++k) {
      if (!x[k]) continue;
      for (int c : st.colliders_of(members[k])) {
        const int j = pos[c];
        if (j < 0 || !x[j]) continue;
        if (alone[j] < alone[k] || (alone[j] == alone[k] && j > k)) x[j] = 0;
        else {
          x[k] = 0;
          break;
        }
      }
    }
  };
  struct Ind {
    std::vector<uint8_t> x;
    double f = 0;
  };
  // Fitness of a batch (a generation's new individuals): the values depend on the subsets alone (GroupState), so
  // copies of the state score contiguous parts of the batch on their own threads -- each part in nearest-first
  // order, the next subset the one fewest flips away -- and the search is the same on any number of threads.
  // By default, threads only where a generation's work dwarfs starting them (~50 us each here): a flip
  // recomputes its member's cells, a child is about half the members away from the last one scored.
  const double generation_entries = st.mean_entries_per_flip() * 0.5 * n * (p.ga_population - p.ga_elite);
  const size_t threads = p.threads > 0                                   ? static_cast<size_t>(p.threads)
                         : generation_entries < kParallelGenerationEntries ? 1
                                                                           : worker_count();
  std::vector<GroupState> workers(std::max<size_t>(1, threads), st);
  auto evaluate = [&](std::vector<Ind>& batch, size_t first) {
    const size_t count = batch.size() - first;
    const size_t parts = std::min(workers.size(), count);
    parallel_ranges(count, parts, [&](size_t part, size_t begin, size_t end) {
      GroupState& w = workers[part];
      std::vector<uint8_t> at = w.get();
      std::vector<size_t> todo;
      for (size_t i = first + begin; i < first + end; ++i) todo.push_back(i);
      while (!todo.empty()) {
        size_t pick = 0, fewest = SIZE_MAX;
        for (size_t t = 0; t < todo.size(); ++t) {
          size_t flips = 0;
          for (int k = 0; k < n; ++k) flips += at[k] != batch[todo[t]].x[k];
          if (flips < fewest) fewest = flips, pick = t;
        }
        Ind& ind = batch[todo[pick]];
        w.set(ind.x);
        ind.f = w.value();
        at = ind.x;
        todo.erase(todo.begin() + static_cast<std::ptrdiff_t>(pick));
      }
    });
    o.evaluations += count;
  };
  std::vector<Ind> pop;
  pop.push_back({seed_solution.best});
  pop.push_back({std::vector<uint8_t>(n, 0)});
  while (static_cast<int>(pop.size()) < p.ga_population) {
    std::vector<uint8_t> x(n);
    for (auto& b : x) b = uni(rng) < 0.5;
    repair(x);
    pop.push_back({std::move(x)});
  }
  evaluate(pop, 0);
  auto by_fitness = [](const Ind& a, const Ind& b) { return a.f > b.f; };
  std::stable_sort(pop.begin(), pop.end(), by_fitness);
  double best = pop.front().f;
  int stall = 0;
  std::uniform_int_distribution<int> any(0, p.ga_population - 1);
  while (o.evaluations < p.max_evaluations && stall < p.ga_stall_generations) {
    std::vector<Ind> next(pop.begin(), pop.begin() + p.ga_elite);
    auto tournament = [&]() -> const Ind& {
      const Ind& a = pop[any(rng)];
      const Ind& b = pop[any(rng)];
      return a.f >= b.f ? a : b;
    };
    const uint64_t children =
        std::min<uint64_t>(static_cast<uint64_t>(p.ga_population - p.ga_elite), p.max_evaluations - o.evaluations);
    for (uint64_t c = 0; c < children; ++c) {
      const Ind& a = tournament();
      const Ind& b = tournament();
      std::vector<uint8_t> x = a.x;
      if (uni(rng) < p.ga_crossover)
        for (int k = 0; k < n; ++k)
          if (uni(rng) < 0.5) x[k] = b.x[k];
      for (int k = 0; k < n; ++k)
        if (uni(rng) < pm) x[k] = !x[k];
      repair(x);
      next.push_back({std::move(x)});
    }
    evaluate(next, static_cast<size_t>(p.ga_elite));
    pop = std::move(next);
    std::stable_sort(pop.begin(), pop.end(), by_fitness);
    if (pop.front().f > best + 1e-9 * std::max(1.0, std::abs(best))) best = pop.front().f, stall = 0;
    else ++stall;
  }
  o.best = pop.front().x;
  st.set(o.best);
  o.score = st.value();
  return o;
}

}  // namespace

Result<SearchResult> search_scene(const SceneProblem& pb, const SearchParams& p) {
  if (Status s = p.validate(); !s) return s.error();
  const auto t0 = std::chrono::steady_clock::now();
  const int n = pb.hypotheses;
  std::vector<std::vector<int>> cells_of(n), supports(n);
  for (size_t c = 0; c < pb.cells.cells.size(); ++c) {
    const Cell& cell = pb.cells.cells[c];
    for (uint32_t k = 0; k < cell.count; ++k) {
      const int h = pb.cells.entries[cell.first + k].hyp;
      if (pb.candidate[h] && (cells_of[h].empty() || cells_of[h].back() != static_cast<int>(c)))
        cells_of[h].push_back(static_cast<int>(c));
    }
  }
  for (int h = 0; h < n; ++h)
    for (int s : pb.supporters[h]) supports[s].push_back(h);

  SearchResult out;
  out.in.assign(n, 0);
  out.marginal.assign(n, kNegInf);
  for (const std::vector<int>& members : pb.groups) {
    const auto g0 = std::chrono::steady_clock::now();
    GroupState st(pb, members, cells_of, supports);
    GroupStats gs;
    gs.members = members;
    Outcome o;
    SearchMethod m = p.method;
    if (m == SearchMethod::Exhaustive) {
      double entries = 0;  // mean entries recomputed per flip
      for (int h : members)
        for (int c : cells_of[h]) entries += pb.cells.cells[c].count;
      entries /= std::max<size_t>(1, members.size());
      const int size = static_cast<int>(members.size());
      if (size > p.max_exhaustive || (uint64_t{1} << size) > p.max_evaluations ||
          std::ldexp(std::max(1.0, entries), size) > p.max_exhaustive_work)
        m = p.fallback;
    }
    if (m == SearchMethod::None) {
      o.best.assign(members.size(), 1);
      st.set(o.best);
      o.score = st.consistent() ? st.value() : 0.0;
      o.evaluations = 1;
    } else if (m == SearchMethod::Exhaustive) {
      o = exhaustive(st, members);
    } else {
      if (m == SearchMethod::Greedy || p.ga_seed_greedy) o = greedy_local(st, members, p.max_evaluations);
      else o.best.assign(members.size(), 0);
      if (m == SearchMethod::Genetic) {
        std::vector<double> alone(members.size());
        std::vector<uint8_t> empty(members.size(), 0);
        st.set(empty);
        for (size_t k = 0; k < members.size(); ++k) alone[k] = st.gain(members[k]);
        const uint64_t used = o.evaluations;
        Outcome g = genetic(st, members, p, o, alone);
        g.evaluations += used;
        o = std::move(g);
      }
    }
    gs.method = m;
    gs.evaluations = o.evaluations;
    gs.score = o.score;
    gs.exact = o.exact;
    // marginal contributions at the group's best subset
    for (size_t k = 0; k < members.size(); ++k) {
      const int h = members[k];
      out.in[h] = o.best[k];
      const double g = st.gain(h);
      out.marginal[h] = st.member(h) ? -g : g;
    }
    gs.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - g0).count();
    out.evaluations += gs.evaluations;
    out.groups.push_back(std::move(gs));
  }
  out.terms = evaluate_scene(pb, out.in);
  out.score = out.terms.score(pb.params);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace hvs
