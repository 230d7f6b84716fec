#pragma once
// Internal to the scorer: the scene-composition compute pass (shaders/compose.comp) over one atlas page.
#include <memory>
#include <vector>

#include "render/gpu_renderer_impl.hpp"
#include "render/scene_cells.hpp"

namespace hvs::gpu {

/// An upper bound on the record words that shaders/compose.comp writes for a page whose tiles cover these frame
/// ROIs (on the observed grid of `width` x `height`): every grid pixel inside at least `min_entries` ROIs (2, or 1
/// for a page that records every pixel) may be a record of 2 + 3 n words, n the ROIs that contain it -- entries are
/// only made inside a tile's ROI.
uint64_t record_words_bound(const std::vector<Rect>& rois, int width, int height, uint32_t min_entries);

class ComposePass {
 public:
  static Result<std::unique_ptr<ComposePass>> create(const vk::Context& ctx);
  ~ComposePass();

  /// Uploads the page's tile table and pixel bins. `photometric` per hypothesis of the request. `record_all`:
  /// every pixel with an entry is recorded (the page holds part of a group split over pages).
  Status prepare(const ObservedFrame& obs, const std::vector<Placement>& page, const std::vector<Hypothesis>& hyps,
                 const std::vector<uint8_t>& photometric, const EvidenceParams& evidence,
                 const ComposeParams& compose, const RendererState& st, const vk::BufferAlloc& obs_depth,
                 const vk::BufferAlloc& obs_hsv, bool record_all);
  /// Records the dispatch (after the page's render pass) and the barrier to the host.
  void record(VkCommandBuffer cb);
  /// After the submission: appends the page's records and adds its single-Near counts (per hypothesis).
  /// false: the record buffer was too small; it has been grown, record() and submit again.
  Result<bool> collect(std::vector<uint32_t>& records, std::vector<uint32_t>& near_single);

 private:
  struct Impl;
  explicit ComposePass(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace hvs::gpu
