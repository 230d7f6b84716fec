// hvs_make_demo_scene ASSETS_DIR: writes the demo scene as a BOP dataset under ASSETS_DIR/demo:
//   camera.json, models/obj_00000{1..4}.glb (links to the generated models), test/000001/scene_camera.json
//   (with the camera's pose in the world, which `hvs synth --table` needs), test/000001/scene_gt.json (the true
//   poses) and hypotheses.csv (BOP results format): the four true poses and seven decoys (kDecoys;
//   two are duplicate detections that only the scene search rejects).
// The tape-dispenser parts and the label box stand on a table (world z = 0, Z up), seen from 0.57 m at
// about 48 degrees down. The images (rgb/, depth/) are made from scene_gt.json by `hvs synth`.
// Deterministic: every number below is fixed.
#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

struct Placed {
  int obj_id;
  const char* file;        // in ASSETS_DIR
  Eigen::Vector3d centre;  // world [m]; z = height of the model origin, so the object rests on the table
  double yaw_deg;          // about world Z
  double pitch_deg = 0;    // about the model's y axis first
};

// The cover (tools/make_assets.cpp: profile in (x, z) [cm] about the arch centre: the cutting edge at (5.6, 0.2),
// the inner arc's rear end at 4.25 (cos 165 deg, sin 165 deg); model origin at the bounding-box centre, (0.578,
// 2.4) there) rests on its cutting edge and the rear end of its arch: tipped back by atan(0.90 / 9.705) = 5.30
// degrees about y, its origin 1.7269 cm above the table. Standing on the cutting edge alone, it would float.
constexpr double kCoverPitchDeg = -5.2982;
constexpr double kCoverHeight = 0.017269;

const Placed kObjects[] = {
    {1, "tape_dispenser_base.glb", {-0.100, 0.020, 0.0225}, 10.0},
    {2, "tape_dispenser_roller.glb", {0.020, 0.075, 0.040}, -20.0},
    {3, "tape_dispenser_cover.glb", {0.115, -0.010, kCoverHeight}, 30.0, kCoverPitchDeg},
    {4, "label_box.glb", {0.000, -0.090, 0.020}, 5.0},
};

/// A wrong hypothesis, as a detector might propose it: a true object moved in the world (about its centre), or
/// one placed where nothing is.
struct Decoy {
  int obj_id;
  const char* what;
  Eigen::Vector3d centre;  // world [m]
  double yaw_deg;          // about world Z
  double prior;            // the "detector" score in the CSV
  double pitch_deg = 0;    // about the model's y axis first
};

const Decoy kDecoys[] = {
    {1, "base shifted 3.5 cm sideways", {-0.065, 0.020, 0.0225}, 10.0, 0.81},
    {1, "base again, turned by 2 degrees (a duplicate detection: passes alone, the scene search drops it)",
     {-0.100, 0.020, 0.0225}, 12.0, 0.90},
    {2, "roller floating 6 cm above its place", {0.020, 0.075, 0.100}, -20.0, 0.70},
    {2, "a second roller where there is none", {-0.180, -0.120, 0.040}, 60.0, 0.66},
    {3, "cover turned by 90 degrees", {0.115, -0.010, kCoverHeight}, 120.0, 0.77, kCoverPitchDeg},
    {3, "cover again, turned by 4 degrees (a duplicate detection)", {0.115, -0.010, kCoverHeight}, 34.0, 0.80,
     kCoverPitchDeg},
    {4, "label box turned by 180 degrees", {0.000, -0.090, 0.020}, 185.0, 0.93},
};
const double kTruePrior[] = {0.92, 0.88, 0.85, 0.95};

constexpr double kFx = 580.0, kFy = 580.0, kCx = 319.5, kCy = 239.5;
constexpr int kWidth = 640, kHeight = 480;

/// T_cam_world of an OpenCV camera at `eye` looking at `target`, world Z up.
Eigen::Isometry3d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R_world_cam;
  R_world_cam << x, y, z;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R_world_cam.transpose();
  T.translation() = -(R_world_cam.transpose() * eye);
  return T;
}

std::string numbers(const double* v, int n, double scale, const char* sep) {
  std::string s;
  char buf[64];
  for (int i = 0; i < n; ++i) {
    std::snprintf(buf, sizeof buf, "%.9g", v[i] * scale);
    s += (i ? sep : "") + std::string(buf);
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: hvs_make_demo_scene ASSETS_DIR\n");
    return 2;
  }
  const fs::path assets = argv[1];
  const fs::path demo = assets / "demo";
  const fs::path scene = demo / "test" / "000001";
  fs::create_directories(demo / "models");
  fs::create_directories(scene);

  const Eigen::Isometry3d T_cam_world = look_at({0.0, -0.40, 0.42}, {0.0, 0.0, 0.02});

  std::ofstream(demo / "camera.json") << "{\"cx\": " << kCx << ", \"cy\": " << kCy << ", \"fx\": " << kFx
                                      << ", \"fy\": " << kFy << ", \"width\": " << kWidth << ", \"height\": "
                                      << kHeight << ", \"depth_scale\": 1.0}\n";
  {
    std::ofstream cam(scene / "scene_camera.json");
    const Eigen::Matrix3d Rw = T_cam_world.linear();
    double R[9], t[3];
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R[r * 3 + c] = Rw(r, c);
      t[r] = T_cam_world.translation()(r);
    }
    cam << "{\"1\": {\"cam_K\": [" << kFx << ", 0, " << kCx << ", 0, " << kFy << ", " << kCy
        << ", 0, 0, 1], \"depth_scale\": 1.0, \"cam_R_w2c\": [" << numbers(R, 9, 1, ", ") << "], \"cam_t_w2c\": ["
        << numbers(t, 3, 1000, ", ") << "]}}\n";
  }

  std::ofstream gt(scene / "scene_gt.json");
  std::ofstream csv(demo / "hypotheses.csv");
  csv << "scene_id,im_id,obj_id,score,R,t,time\n";
  gt << "{\"1\": [";
  bool first = true;
  auto pose_of = [&](const Eigen::Vector3d& centre, double yaw_deg, double pitch_deg, double* R, double* t) {
    Eigen::Isometry3d T_world_model = Eigen::Isometry3d::Identity();
    T_world_model.linear() = Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                             Eigen::AngleAxisd(pitch_deg * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
    T_world_model.translation() = centre;
    const Eigen::Isometry3d T = T_cam_world * T_world_model;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R[r * 3 + c] = T.linear()(r, c);
      t[r] = T.translation()(r);
    }
  };
  char prior[32];
  int line = 1;  // the header
  for (const Placed& o : kObjects) {
    char link[32];
    std::snprintf(link, sizeof link, "obj_%06d.glb", o.obj_id);
    const fs::path l = demo / "models" / link;
    std::error_code ec;
    fs::remove(l, ec);
    fs::create_symlink(fs::path("..") / ".." / o.file, l);

    double R[9], t[3];
    pose_of(o.centre, o.yaw_deg, o.pitch_deg, R, t);
    std::snprintf(prior, sizeof prior, "%.2f", kTruePrior[o.obj_id - 1]);
    csv << "1,1," << o.obj_id << "," << prior << "," << numbers(R, 9, 1, " ") << "," << numbers(t, 3, 1000, " ")
        << ",-1\n";
    std::printf("hypotheses.csv line %d: obj %d, true pose\n", ++line, o.obj_id);
    for (const Decoy& d : kDecoys) {
      if (d.obj_id != o.obj_id) continue;
      double Rd[9], td[3];
      pose_of(d.centre, d.yaw_deg, d.pitch_deg, Rd, td);
      std::snprintf(prior, sizeof prior, "%.2f", d.prior);
      csv << "1,1," << d.obj_id << "," << prior << "," << numbers(Rd, 9, 1, " ") << "," << numbers(td, 3, 1000, " ")
          << ",-1\n";
      std::printf("hypotheses.csv line %d: obj %d, decoy: %s\n", ++line, d.obj_id, d.what);
    }
    gt << (first ? "" : ", ") << "{\"cam_R_m2c\": [" << numbers(R, 9, 1, ", ") << "], \"cam_t_m2c\": ["
       << numbers(t, 3, 1000, ", ") << "], \"obj_id\": " << o.obj_id << "}";
    first = false;
  }
  gt << "]}\n";
  std::printf("demo scene written to %s\n", demo.c_str());
  return 0;
}
