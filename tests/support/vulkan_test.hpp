#pragma once
// A GoogleTest fixture with a Vulkan context; after each test it fails on any validation-layer message
// (ctest sets HVS_VK_VALIDATION=1). Subclasses release their device objects in release().
#include <gtest/gtest.h>

#include <memory>

#include "render/vk_context.hpp"

namespace hvs::test {

class VulkanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto ctx = vk::Context::create();
    ASSERT_TRUE(ctx.ok()) << ctx.message();
    ctx_ = std::move(ctx).value();
  }
  void TearDown() override {
    release();
    if (!ctx_) return;
    const auto msgs = ctx_->validation_messages();
    EXPECT_TRUE(msgs.empty()) << msgs.size() << " validation message(s), first: " << msgs.front();
  }
  /// Destroys what the test made on the device, before the messages are checked.
  virtual void release() {}

  std::unique_ptr<vk::Context> ctx_;
};

}  // namespace hvs::test
