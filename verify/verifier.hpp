#pragma once
// Verification of object hypotheses against one frame: render every hypothesis into its tile, measure the
// evidence (GPU compute or CPU reference), judge each one.
#include <memory>
#include <vector>

#include "core/frame.hpp"
#include "core/hypothesis.hpp"
#include "render/renderer.hpp"
#include "verify/verdict.hpp"

namespace hvs {

struct HypothesisResult {
  int index = 0;              ///< position in the request
  Hypothesis hypothesis;
  HypothesisEvidence evidence;
  Verdict verdict;
};

/// Where the evidence is computed.
class EvidenceBackend {
 public:
  virtual ~EvidenceBackend() = default;
  /// Evidence for each hypothesis, in request order. Errors name the hypothesis.
  virtual Result<std::vector<HypothesisEvidence>> score(const ObservedFrame& observed,
                                                        const std::vector<Hypothesis>& hyps) = 0;
};

/// CPU reference backend: CpuRenderer tiles + score_tile.
std::unique_ptr<EvidenceBackend> make_cpu_backend(const RenderModelLibrary& models, const RenderParams& render,
                                                  const EvidenceParams& evidence);

/// Verifies `hyps` against `frame`: evidence from `backend`, verdicts from `params`; results sorted by
/// descending score (accepted first).
Result<std::vector<HypothesisResult>> verify_hypotheses(EvidenceBackend& backend, const Frame& frame,
                                                        const std::vector<Hypothesis>& hyps,
                                                        const VerifyParams& params);

}  // namespace hvs
