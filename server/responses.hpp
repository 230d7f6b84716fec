#pragma once
// A finished job as its hvs.v1 response. The gRPC handlers (server/service*.cpp) and the queue worker
// (server/queue_worker.hpp) answer with these, so a frame gets the same message whichever way it came.
#include "hvs/v1/messages.pb.h"
#include "server/convert.hpp"
#include "server/scheduler.hpp"

namespace hvs::server {

/// A verification: every hypothesis's verdict and cues (ranked), the scene when searched, the timings, and the
/// verified scene as glTF binary when the request asked for it.
void fill_verify_response(const VerifyInput& in, const JobOutput& out, v1::VerifyResponse* res);

/// A recognition (out.recognition set): the recognised objects as Detection3D with their cues, the scene, the
/// segments, the support plane and the timings.
void fill_recognize_response(const RecognizeWireInput& in, const JobOutput& out, v1::RecognizeResponse* res);

}  // namespace hvs::server
