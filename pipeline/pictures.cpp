#include "pipeline/pictures.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace hvs::pipeline {
namespace {

// BGR colours.
const cv::Scalar kAccepted(60, 220, 60), kRejected(50, 50, 235), kSitePass(90, 255, 90), kSiteFail(60, 60, 255),
    kWhite(255, 255, 255), kPanel(25, 25, 25);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

std::string fmt(const char* format, double a) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, a);
  return buf;
}

/// The frame's colour as BGR, or its depth in grey when it has no colour.
cv::Mat base_image(const Frame& f) {
  const int W = f.camera.width, H = f.camera.height;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(0, 0, 0));
  if (!f.color.empty()) {
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const Rgb8 c = f.color.at(u, v);
        img.at<cv::Vec3b>(v, u) = {c.b, c.g, c.r};
      }
    return img;
  }
  float lo = 1e30f, hi = 0;
  for (float d : f.depth.data)
    if (d > 0) lo = std::min(lo, d), hi = std::max(hi, d);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const float d = f.depth.at(u, v);
      if (d <= 0) continue;
      const auto g = static_cast<uint8_t>(230 - 180 * (hi > lo ? (d - lo) / (hi - lo) : 0));
      img.at<cv::Vec3b>(v, u) = {g, g, g};
    }
  return img;
}

/// Text on a translucent dark box; (x, y) is the box's top-left corner.
void label(cv::Mat& img, const std::string& text, cv::Point at, double scale, const cv::Scalar& color) {
  int base = 0;
  const cv::Size ts = cv::getTextSize(text, kFont, scale, 1, &base);
  cv::Rect box(at.x, at.y, ts.width + 6, ts.height + base + 4);
  box &= cv::Rect(0, 0, img.cols, img.rows);
  if (box.area() > 0) {
    cv::Mat roi = img(box);
    cv::Mat dark(roi.size(), roi.type(), kPanel);
    cv::addWeighted(roi, 0.35, dark, 0.65, 0, roi);
  }
  cv::putText(img, text, {at.x + 3, at.y + ts.height + 2}, kFont, scale, color, 1, cv::LINE_AA);
}

cv::Size label_size(const std::string& text, double scale) {
  int base = 0;
  const cv::Size ts = cv::getTextSize(text, kFont, scale, 1, &base);
  return {ts.width + 6, ts.height + base + 4};
}

bool free_of(const cv::Rect& r, const std::vector<cv::Rect>& taken, const cv::Size& image) {
  if (r.x < 0 || r.y < 0 || r.x + r.width > image.width || r.y + r.height > image.height) return false;
  return std::none_of(taken.begin(), taken.end(), [&](const cv::Rect& t) { return (t & r).area() > 0; });
}

/// The first of `candidates` (top-left corners of a box of `size`) that is inside the image and overlaps none of
/// `taken`; else the first one, moved into the image.
cv::Rect place(const std::vector<cv::Point>& candidates, const cv::Size& size, const std::vector<cv::Rect>& taken,
               const cv::Size& image) {
  for (const cv::Point& p : candidates)
    if (cv::Rect r(p, size); free_of(r, taken, image)) return r;
  cv::Rect r(candidates.front(), size);
  r.x = std::clamp(r.x, 0, std::max(0, image.width - r.width));
  r.y = std::clamp(r.y, 0, std::max(0, image.height - r.height));
  return r;
}

/// Reject reasons in a few words for the labels.
std::string short_reason(const std::string& reason) {
  if (reason == "too_many_conflicts") return "conflicts";
  if (reason == "too_few_inliers") return "inliers";
  if (reason == "hue_mismatch") return "hue";
  if (reason == "site_below_threshold") return "site ncc";
  if (reason == "not_visible") return "not visible";
  return reason;
}

/// Silhouette of a tile as a frame-sized mask region: contours in frame pixels.
std::vector<std::vector<cv::Point>> silhouette(const TileRender& t) {
  std::vector<std::vector<cv::Point>> contours;
  if (t.roi.empty() || t.color.empty()) return contours;
  cv::Mat mask(t.roi.height, t.roi.width, CV_8UC1);
  for (int v = 0; v < t.roi.height; ++v)
    for (int u = 0; u < t.roi.width; ++u) mask.at<uint8_t>(v, u) = t.color.at(u, v).a ? 255 : 0;
  cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE, cv::Point(t.roi.u0, t.roi.v0));
  return contours;
}

/// Blue (-1) - white (0) - red (+1), ColorBrewer RdBu end points, as BGR.
cv::Vec3b diverging(double x) {
  x = std::clamp(x, -1.0, 1.0);
  const cv::Vec3d white(247, 247, 247), blue(172, 102, 33), red(43, 24, 178);
  const cv::Vec3d c = x < 0 ? white + (-x) * (blue - white) : white + x * (red - white);
  return {static_cast<uint8_t>(std::lround(c[0])), static_cast<uint8_t>(std::lround(c[1])),
          static_cast<uint8_t>(std::lround(c[2]))};
}

ColorImage to_color_image(const cv::Mat& img) {
  ColorImage out(img.cols, img.rows);
  for (int v = 0; v < img.rows; ++v) {
    const cv::Vec3b* row = img.ptr<cv::Vec3b>(v);
    for (int u = 0; u < img.cols; ++u) out.at(u, v) = Rgb8{row[u][2], row[u][1], row[u][0]};
  }
  return out;
}

}  // namespace

ColorImage draw_overlay(const Frame& frame, const std::vector<OverlayItem>& items, double min_site_ncc,
                        const std::vector<std::vector<int>>& segments) {
  cv::Mat img = base_image(frame);
  const cv::Size size = img.size();
  std::vector<cv::Rect> taken;

  // Segments: a 35 % tint and a thin outline in one colour of a fixed palette each, with an "S<index>" label.
  static const cv::Scalar kSegment[] = {{230, 160, 40}, {40, 200, 230}, {200, 80, 220}, {80, 220, 160},
                                        {240, 120, 120}, {120, 140, 255}, {60, 240, 240}, {200, 200, 90}};
  std::vector<std::pair<cv::Point, std::string>> segment_labels;
  for (size_t k = 0; k < segments.size(); ++k) {
    cv::Mat mask(size, CV_8UC1, cv::Scalar(0));
    for (int p : segments[k])
      if (p >= 0 && p < size.width * size.height) mask.at<uint8_t>(p / size.width, p % size.width) = 255;
    const cv::Scalar c = kSegment[k % (sizeof kSegment / sizeof kSegment[0])];
    cv::Mat tinted = img.clone();
    tinted.setTo(c, mask);
    cv::addWeighted(img, 0.65, tinted, 0.35, 0, img);
    std::vector<std::vector<cv::Point>> outline;
    cv::findContours(mask, outline, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    cv::drawContours(img, outline, -1, c, 1, cv::LINE_AA);
    if (!outline.empty()) {
      cv::Rect bb = cv::boundingRect(outline[0]);
      for (const auto& o : outline) bb |= cv::boundingRect(o);
      segment_labels.emplace_back(cv::Point(bb.x + bb.width, bb.y + bb.height), "S" + std::to_string(k));
    }
  }
  std::vector<std::vector<std::vector<cv::Point>>> contours(items.size());
  for (size_t i = 0; i < items.size(); ++i)
    if (items[i].tile) contours[i] = silhouette(*items[i].tile);

  // Accepted objects lightly tinted, then the contours: rejected first, so that accepted ones stay on top.
  cv::Mat tint = img.clone();
  for (size_t i = 0; i < items.size(); ++i)
    if (items[i].accepted) cv::drawContours(tint, contours[i], -1, kAccepted, cv::FILLED, cv::LINE_AA);
  cv::addWeighted(img, 0.9, tint, 0.1, 0, img);
  int n_accepted = 0;
  for (int pass = 0; pass < 2; ++pass)
    for (size_t i = 0; i < items.size(); ++i) {
      if (items[i].accepted != (pass == 1)) continue;
      n_accepted += items[i].accepted;
      cv::drawContours(img, contours[i], -1, items[i].accepted ? kAccepted : kRejected, items[i].accepted ? 2 : 1,
                       cv::LINE_AA);
    }

  // Legend, then the labels ("obj_id score [reason]") next to their silhouettes, accepted ones first.
  const std::string legend[4] = {"accepted " + std::to_string(n_accepted),
                                 "rejected " + std::to_string(static_cast<int>(items.size()) - n_accepted),
                                 fmt("site ncc >= %.2f", min_site_ncc), fmt("site ncc < %.2f", min_site_ncc)};
  const cv::Scalar legend_color[4] = {kAccepted, kRejected, kSitePass, kSiteFail};
  int y = 4;
  for (int k = 0; k < 4; ++k) {
    const cv::Size ls = label_size(legend[k], 0.42);
    label(img, legend[k], {4, y}, 0.42, legend_color[k]);
    taken.emplace_back(4, y, ls.width, ls.height);
    y += ls.height + 2;
  }
  for (int pass = 1; pass >= 0; --pass)
    for (size_t i = 0; i < items.size(); ++i) {
      const OverlayItem& it = items[i];
      if (it.accepted != (pass == 1) || contours[i].empty()) continue;
      cv::Rect bb = cv::boundingRect(contours[i][0]);
      for (const auto& c : contours[i]) bb |= cv::boundingRect(c);
      std::string text = std::to_string(it.obj_id) + " " + fmt("%.2f", it.score);
      if (!it.accepted && !it.reason.empty()) text += " " + short_reason(it.reason);
      const cv::Size ls = label_size(text, 0.42);
      const int above = bb.y - ls.height - 1, below = bb.y + bb.height + 1, right = bb.x + bb.width - ls.width;
      const cv::Rect r = place({{bb.x, above}, {right, above}, {bb.x, below}, {right, below}, {bb.x, bb.y + 1},
                                {bb.x + bb.width + 2, bb.y}, {bb.x - ls.width - 2, bb.y}},
                               ls, taken, size);
      label(img, text, r.tl(), 0.42, it.accepted ? kAccepted : kRejected);
      taken.push_back(r);
    }

  for (const auto& [corner, text] : segment_labels) {  // bottom right of each segment
    const cv::Size ls = label_size(text, 0.38);
    const cv::Rect r = place({{corner.x + 2, corner.y - ls.height}, {corner.x + 2, corner.y + 2},
                              {corner.x - ls.width, corner.y + 2}},
                             ls, taken, size);
    label(img, text, r.tl(), 0.38, kWhite);
    taken.push_back(r);
  }

  // Correlation sites as small squares with their NCC: every visible site of an accepted hypothesis, and the
  // failing ones of hypotheses rejected for a site (the others were rejected on depth or colour).
  std::vector<const SiteEvidence*> shown;
  for (int pass = 1; pass >= 0; --pass)
    for (const OverlayItem& it : items) {
      if (it.accepted != (pass == 1) || (!it.accepted && it.reason != "site_below_threshold")) continue;
      for (const SiteEvidence& s : it.sites)
        if (s.visible() && (it.accepted || s.ncc < min_site_ncc)) shown.push_back(&s);
    }
  for (const SiteEvidence* s : shown) {  // squares first, so that no number covers one
    const cv::Scalar c = s->ncc >= min_site_ncc ? kSitePass : kSiteFail;
    cv::rectangle(img, cv::Rect(s->u - 3, s->v - 3, 7, 7), cv::Scalar(0, 0, 0), 3);
    cv::rectangle(img, cv::Rect(s->u - 3, s->v - 3, 7, 7), c, 1);
    taken.emplace_back(s->u - 4, s->v - 4, 9, 9);
  }
  for (const SiteEvidence* s : shown) {
    const cv::Scalar c = s->ncc >= min_site_ncc ? kSitePass : kSiteFail;
    const std::string text = fmt("%.2f", s->ncc);
    int base = 0;
    const cv::Size ts = cv::getTextSize(text, kFont, 0.33, 1, &base);
    const cv::Size box(ts.width + 2, ts.height + base + 2);
    const int u = s->u, v = s->v, cy = v - box.height / 2;
    const cv::Rect r = place({{u + 6, cy}, {u - 6 - box.width, cy}, {u - box.width / 2, v - 6 - box.height},
                              {u - box.width / 2, v + 6}, {u + 6, cy - box.height}, {u + 6, cy + box.height},
                              {u - 6 - box.width, cy - box.height}, {u - 6 - box.width, cy + box.height}},
                             box, taken, size);
    const cv::Point at(r.x + 1, r.y + 1 + ts.height);
    cv::putText(img, text, at, kFont, 0.33, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
    cv::putText(img, text, at, kFont, 0.33, c, 1, cv::LINE_AA);
    taken.push_back(r);
  }
  return to_color_image(img);
}

Result<ColorImage> draw_depth_error(const Frame& frame, const DepthImage& rendered, double clip_m) {
  cv::Mat img = base_image(frame);
  const int W = img.cols, H = img.rows;
  if (rendered.width != W || rendered.height != H) return Error{"depth error: the rendered depth does not match the frame"};
  std::vector<double> abs_mm;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      cv::Vec3b& px = img.at<cv::Vec3b>(v, u);
      const float r = rendered.at(u, v), o = frame.depth.at(u, v);
      if (r <= 0) {
        const uint8_t g = static_cast<uint8_t>((px[0] * 0.114 + px[1] * 0.587 + px[2] * 0.299) * 0.35);
        px = {g, g, g};
      } else if (o <= 0) {
        px = {0, 0, 0};
      } else {
        px = diverging((r - o) / clip_m);
        abs_mm.push_back(std::abs(r - o) * 1e3);
      }
    }

  // Colour bar with its scale, and the statistics of |diff| (bop_toolkit's depth_diff numbers).
  const double clip_mm = clip_m * 1e3;
  const int bw = 180, bh = 10, bx = W - bw - 14, by = H - 40;
  cv::Mat panel = img(cv::Rect(bx - 8, by - 22, bw + 16, 56));
  cv::Mat dark(panel.size(), panel.type(), kPanel);
  cv::addWeighted(panel, 0.3, dark, 0.7, 0, panel);
  for (int x = 0; x < bw; ++x)
    cv::line(img, {bx + x, by}, {bx + x, by + bh}, cv::Scalar(diverging(2.0 * x / (bw - 1) - 1.0)), 1);
  cv::rectangle(img, cv::Rect(bx - 1, by - 1, bw + 2, bh + 2), kWhite, 1);
  cv::putText(img, "rendered - observed [mm]", {bx, by - 8}, kFont, 0.38, kWhite, 1, cv::LINE_AA);
  const std::string ticks[3] = {fmt("%+.1f", -clip_mm), "0", fmt("%+.1f", clip_mm)};
  for (int k = 0; k < 3; ++k) {
    const cv::Size ts = cv::getTextSize(ticks[k], kFont, 0.35, 1, nullptr);
    const int x = std::clamp(bx + k * bw / 2 - ts.width / 2, bx - 6, bx + bw + 6 - ts.width);
    cv::putText(img, ticks[k], {x, by + bh + 14}, kFont, 0.35, kWhite, 1, cv::LINE_AA);
  }
  std::string stats = "no pixel with both depths";
  if (!abs_mm.empty()) {
    std::vector<double> s = abs_mm;
    std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
    const double median = s[s.size() / 2];
    double sum = 0, lo = 1e30, hi = 0;
    for (double x : abs_mm) sum += x, lo = std::min(lo, x), hi = std::max(hi, x);
    char buf[160];
    std::snprintf(buf, sizeof buf, "|diff| mm: min %.1f  median %.1f  mean %.1f  max %.1f  (%zu px)", lo, median,
                  sum / abs_mm.size(), hi, abs_mm.size());
    stats = buf;
  }
  label(img, "depth error of the accepted hypotheses, clipped at +/-" + fmt("%.1f mm", clip_mm) + " (tolerance)",
        {4, 4}, 0.42, kWhite);
  label(img, stats, {4, 24}, 0.42, kWhite);
  label(img, "black: no observed depth", {4, 44}, 0.42, kWhite);
  return to_color_image(img);
}

Result<VerificationPictures> verification_pictures(Renderer& renderer, const Frame& frame,
                                                   const std::vector<Hypothesis>& hyps,
                                                   const std::vector<HypothesisResult>& results,
                                                   const VerifyParams& params) {
  auto tiles = renderer.render_tiles(frame.camera, hyps);
  if (!tiles) return tiles.error();
  std::vector<OverlayItem> items;
  std::vector<Hypothesis> accepted;
  for (const HypothesisResult& r : results) {
    items.push_back({&(*tiles)[r.index], r.hypothesis.model_id, r.verdict.score, r.verdict.accepted,
                     r.verdict.accepted ? "" : reason_name(r.verdict.reason), r.evidence.sites});
    if (r.verdict.accepted) accepted.push_back(r.hypothesis);
  }
  VerificationPictures out;
  out.overlay = draw_overlay(frame, items, params.min_site_ncc);
  DepthImage rendered(frame.camera.width, frame.camera.height);
  if (!accepted.empty()) {
    auto full = renderer.render_full(frame.camera, accepted);
    if (!full) return full.error();
    rendered = std::move(full->depth);
  }
  // Clipped at the depth tolerance th(z) = max(floor, k z^2) of render/evidence.hpp at the median rendered depth.
  std::vector<float> z;
  for (float d : rendered.data)
    if (d > 0) z.push_back(d);
  double zmed = 0;
  if (!z.empty()) {
    std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
    zmed = z[z.size() / 2];
  }
  const EvidenceParams& ep = params.evidence;
  const double clip = std::max<double>(ep.depth_inlier_m, ep.depth_inlier_per_m2 * zmed * zmed);
  auto depth_error = draw_depth_error(frame, rendered, clip);
  if (!depth_error) return depth_error.error();
  out.depth_error = std::move(*depth_error);
  return out;
}

Result<ColorImage> recognition_overlay(Renderer& renderer, const Frame& frame, const std::vector<Hypothesis>& hyps,
                                       const std::vector<HypothesisResult>& results,
                                       const std::vector<double>& scores,
                                       const std::vector<std::vector<int>>& segments, double min_site_ncc) {
  std::vector<Hypothesis> accepted;
  std::vector<size_t> shown;
  for (size_t i = 0; i < results.size(); ++i)
    if (results[i].verdict.accepted) accepted.push_back(hyps[results[i].index]), shown.push_back(i);
  std::vector<TileRender> tiles;
  if (!accepted.empty()) {
    auto t = renderer.render_tiles(frame.camera, accepted);
    if (!t) return t.error();
    tiles = std::move(t).value();
  }
  std::vector<OverlayItem> items;
  for (size_t k = 0; k < shown.size(); ++k) {
    const HypothesisResult& r = results[shown[k]];
    const double score = static_cast<size_t>(r.index) < scores.size() ? scores[r.index] : r.verdict.score;
    items.push_back({&tiles[k], r.hypothesis.model_id, score, true, "", r.evidence.sites});
  }
  return draw_overlay(frame, items, min_site_ncc, segments);
}

}  // namespace hvs::pipeline
