#include "core/capture/calibrate.h"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <queue>
#include <random>

#include "core/capture/bundle_adjust.h"
#include "core/error.h"
#include "core/stats.h"
#include "core/strings.h"

namespace facerig {

namespace fs = std::filesystem;

// ===== calibration

namespace {

struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Vec3 t = Vec3::Zero();
  Pose operator*(const Pose& o) const { return {R * o.R, R * o.t + t}; }
  Pose inverse() const { return {R.transpose(), -(R.transpose() * t)}; }
};

Pose from_cv(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat Rm;
  cv::Rodrigues(rvec, Rm);
  Pose p;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) p.R(r, c) = Rm.at<double>(r, c);
    p.t[r] = tvec.at<double>(r);
  }
  return p;
}

// The rotation nearest the mean of several.
Eigen::Matrix3d mean_rotation(const std::vector<Eigen::Matrix3d>& Rs) {
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (const auto& R : Rs) S += R;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(S, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

struct CameraViews {
  std::string name;
  cv::Size size;
  std::map<std::string, std::vector<cv::Point2f>> corners;  // by file stem (the instant)
  std::map<std::string, std::string> file;                  // stem -> file name
  cv::Mat K, D;
  std::map<std::string, Pose> board;  // board -> camera, per view (by stem)
  double rms = 0;
  int images = 0;
  size_t dropped = 0;  // views whose corners were misfound
};

// The board's inner corners in its own plane (mm), row by row.
std::vector<cv::Point3f> board_points(const Checkerboard& b) {
  std::vector<cv::Point3f> object;
  for (int r = 0; r < b.rows; ++r)
    for (int c = 0; c < b.cols; ++c) object.emplace_back(static_cast<float>(c * b.square_mm), static_cast<float>(r * b.square_mm), 0.f);
  return object;
}

// One subfolder a camera, sorted by name.
std::vector<fs::path> camera_folders(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw Error(dir.string(), "", "not a folder (one subfolder of board images per camera expected)");
  std::vector<fs::path> cam_dirs;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory()) cam_dirs.push_back(e.path());
  std::sort(cam_dirs.begin(), cam_dirs.end());
  if (cam_dirs.empty()) throw Error(dir.string(), "", "no camera folders inside");
  return cam_dirs;
}

// An image as grey samples: 8 bits for an 8-bit file; a 16-bit file's at full depth (float,
// 0-255 scale), so that corners are refined on every level it has.
cv::Mat grey_of(const Image& im) {
  cv::Mat grey;
  if (im.rgba16.empty()) {
    cv::cvtColor(cv::Mat(im.height, im.width, CV_8UC4, const_cast<unsigned char*>(im.rgba.data())), grey, cv::COLOR_RGBA2GRAY);
    return grey;
  }
  cv::Mat rgba;
  cv::Mat(im.height, im.width, CV_16UC4, const_cast<uint16_t*>(im.rgba16.data())).convertTo(rgba, CV_32F, 1.0 / 257);
  cv::cvtColor(rgba, grey, cv::COLOR_RGBA2GRAY);
  return grey;
}

// The board's corners in one image, or false where it is not found (found on 8 bits,
// refined at the image's own depth).
bool find_corners(const fs::path& f, const Checkerboard& b, cv::Size& size, std::vector<cv::Point2f>& corners) {
  const cv::Mat grey = grey_of(read_image(f));
  if (size.width == 0) size = grey.size();
  if (grey.size() != size) throw Error(f.string(), "", "image size differs from the camera's other images");
  cv::Mat grey8 = grey;
  if (grey.depth() != CV_8U) grey.convertTo(grey8, CV_8U);
  if (!cv::findChessboardCorners(grey8, cv::Size(b.cols, b.rows), corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
    return false;
  cv::cornerSubPix(grey, corners, cv::Size(5, 5), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 40, 0.001));
  return true;
}

// One camera's views of the board: every image of its folder (any format), keyed by
// file stem so that views of one instant match across cameras whatever their format.
CameraViews find_camera_views(const fs::path& cd, const Checkerboard& b) {
  CameraViews cv_;
  cv_.name = cd.filename().string();
  const std::vector<fs::path> files = image_files(cd);
  cv_.images = static_cast<int>(files.size());
  for (const auto& f : files) {
    const std::string stem = f.stem().string();
    if (cv_.file.count(stem)) throw Error(f.string(), "", "a second image of the instant '" + stem + "' (" + cv_.file[stem] + ")");
    cv_.file[stem] = f.filename().string();
    std::vector<cv::Point2f> corners;
    if (find_corners(f, b, cv_.size, corners)) cv_.corners[stem] = corners;
  }
  if (cv_.corners.size() < 3)
    throw Error(cd.string(), "",
                "the board was found in " + std::to_string(cv_.corners.size()) + " of " + std::to_string(files.size()) +
                    " images (at least 3 needed): check the board's size, given as inner corners, columns x rows");
  return cv_;
}

// calibrateCamera over the camera's views; a view whose corners were found wrongly (a
// corner on the wrong square, the order reversed) fits far worse than the others: it is
// dropped and the camera calibrated again. Fills K, D, board and rms; returns the dropped
// views' names with their errors.
std::vector<std::string> calibrate_camera(CameraViews& cv_, const std::vector<cv::Point3f>& object) {
  std::vector<std::vector<cv::Point2f>> img;
  std::vector<std::string> names;
  for (const auto& [stem, c] : cv_.corners) {
    img.push_back(c);
    names.push_back(stem);
  }
  std::vector<std::vector<cv::Point3f>> obj(img.size(), object);
  std::vector<cv::Mat> rvecs, tvecs;
  std::vector<std::string> dropped;
  for (;;) {
    cv::Mat dev_in, dev_ex, per_view;
    cv_.rms = cv::calibrateCamera(obj, img, cv_.size, cv_.K, cv_.D, rvecs, tvecs, dev_in, dev_ex, per_view, cv::CALIB_FIX_K3,
                                  cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
    std::vector<double> errs(per_view.begin<double>(), per_view.end<double>());
    const double cut = std::max(1.0, 4 * median(errs));
    const size_t worst = std::max_element(errs.begin(), errs.end()) - errs.begin();
    if (errs[worst] <= cut || obj.size() <= 3) break;
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s (%.2f px)", cv_.file[names[worst]].c_str(), errs[worst]);
    dropped.push_back(buf);
    obj.erase(obj.begin() + worst);
    img.erase(img.begin() + worst);
    cv_.corners.erase(names[worst]);
    names.erase(names.begin() + worst);
  }
  for (size_t k = 0; k < names.size(); ++k) cv_.board[names[k]] = from_cv(rvecs[k], tvecs[k]);
  cv_.dropped = dropped.size();
  return dropped;
}

// Camera c from camera a: the board's pose in each, composed, over every view both found
// the board in (rotations averaged by SVD, translations by the mean). Returns how many.
int relative_pose(const CameraViews& a, const CameraViews& c, Pose& out) {
  std::vector<Eigen::Matrix3d> Rs;
  Vec3 tsum = Vec3::Zero();
  for (const auto& [name, Pb] : c.board) {
    auto it = a.board.find(name);
    if (it == a.board.end()) continue;
    const Pose rel = Pb * it->second.inverse();
    Rs.push_back(rel.R);
    tsum += rel.t;
  }
  if (Rs.empty()) return 0;
  out.R = mean_rotation(Rs);
  out.t = tsum / static_cast<double>(Rs.size());
  return static_cast<int>(Rs.size());
}

// Every camera's pose relative to the first, through shared views: breadth first over
// the cameras that share views, so a camera that never sees the board with the first
// one is reached through another.
std::vector<Pose> poses_from_reference(const std::vector<CameraViews>& cams, const std::vector<fs::path>& cam_dirs) {
  const int nc = static_cast<int>(cams.size());
  std::vector<Pose> from_ref(nc);
  std::vector<uint8_t> reached(nc, 0);
  reached[0] = 1;
  std::queue<int> q;
  q.push(0);
  while (!q.empty()) {
    const int a = q.front();
    q.pop();
    for (int c = 0; c < nc; ++c) {
      Pose rel;
      if (reached[c] || relative_pose(cams[a], cams[c], rel) == 0) continue;
      from_ref[c] = rel * from_ref[a];
      reached[c] = 1;
      q.push(c);
    }
  }
  for (int c = 0; c < nc; ++c)
    if (!reached[c])
      throw Error(cam_dirs[c].string(), "", "shares no view of the board with the other cameras (same file stem, board found in both)");
  return from_ref;
}

// The rig as the cameras' own calibrations and the chained poses give it.
std::vector<Camera> initial_rig(const std::vector<CameraViews>& cams, const std::vector<Pose>& from_ref) {
  std::vector<Camera> rig(cams.size());
  for (size_t c = 0; c < cams.size(); ++c) {
    Camera& cam = rig[c];
    cam.name = cams[c].name;
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) cam.K(r, k) = cams[c].K.at<double>(r, k);
    for (int k = 0; k < 5 && k < static_cast<int>(cams[c].D.total()); ++k) cam.dist[k] = cams[c].D.at<double>(k);
    cam.R = from_ref[c].R;
    cam.t = from_ref[c].t;
    cam.width = cams[c].size.width;
    cam.height = cams[c].size.height;
  }
  return rig;
}

// Every view placed once in the reference frame (the mean over the cameras that found
// it), with each camera's corners of it: what the joint adjustment starts from.
void place_views(const std::vector<CameraViews>& cams, const std::vector<Pose>& from_ref, std::vector<TargetPose>& views,
                 std::vector<TargetSighting>& sightings) {
  std::map<std::string, std::vector<int>> seen_by;
  for (size_t c = 0; c < cams.size(); ++c)
    for (const auto& [name, p] : cams[c].board) seen_by[name].push_back(static_cast<int>(c));
  for (const auto& [name, cs] : seen_by) {
    std::vector<Eigen::Matrix3d> Rs;
    Vec3 tsum = Vec3::Zero();
    for (int c : cs) {
      const Pose in_ref = from_ref[c].inverse() * cams[c].board.at(name);
      Rs.push_back(in_ref.R);
      tsum += in_ref.t;
    }
    views.push_back({mean_rotation(Rs), tsum / static_cast<double>(cs.size())});
    for (int c : cs) {
      TargetSighting s;
      s.camera = c;
      s.view = static_cast<int>(views.size()) - 1;
      for (const auto& p : cams[c].corners.at(name)) s.pixels.emplace_back(p.x, p.y);
      sightings.push_back(std::move(s));
    }
  }
}

CalibrationResult calibration_result(const std::vector<Camera>& rig, const std::vector<CameraViews>& cams, const BundleReport& ba) {
  CalibrationResult res;
  res.converged = ba.converged;
  res.rejected_corners = ba.rejected;
  for (size_t c = 0; c < rig.size(); ++c) {
    res.rig.cameras.push_back(rig[c]);
    CameraCalibration cc;
    cc.name = rig[c].name;
    cc.views = static_cast<int>(cams[c].board.size());
    cc.dropped = static_cast<int>(cams[c].dropped);
    cc.images = cams[c].images;
    cc.single_camera_px = cams[c].rms;
    cc.reprojection_px = ba.camera_rms_px[c];
    for (const auto& [stem, p] : cams[c].board) cc.found.push_back(cams[c].file.at(stem));
    res.cameras.push_back(cc);
  }
  res.rig_reprojection_px = ba.rms_px;
  return res;
}

}  // namespace

CalibrationResult calibrate_rig(const fs::path& dir, const Checkerboard& b, const std::function<void(const std::string&)>& log) {
  if (b.cols < 2 || b.rows < 2 || !(b.square_mm > 0)) throw Error("", "board", "needs at least 2 x 2 inner corners and a square size > 0");
  const std::vector<fs::path> cam_dirs = camera_folders(dir);
  const std::vector<cv::Point3f> object = board_points(b);
  std::vector<CameraViews> cams;
  for (const auto& cd : cam_dirs) {
    CameraViews cv_ = find_camera_views(cd, b);
    const std::vector<std::string> dropped = calibrate_camera(cv_, object);
    if (log) {
      char buf[200];
      std::snprintf(buf, sizeof buf, "%s: board in %zu of %d images, reprojection %.3f px", cv_.name.c_str(),
                    cv_.board.size() + dropped.size(), cv_.images, cv_.rms);
      log(buf + (dropped.empty() ? std::string() : "; views dropped as misdetected: " + join(dropped, ", ")));
    }
    cams.push_back(std::move(cv_));
  }
  const std::vector<Pose> from_ref = poses_from_reference(cams, cam_dirs);
  std::vector<Camera> rig = initial_rig(cams, from_ref);
  std::vector<TargetPose> views;
  std::vector<TargetSighting> sightings;
  place_views(cams, from_ref, views, sightings);
  std::vector<Vec3> target;
  for (const auto& p : object) target.emplace_back(p.x, p.y, p.z);
  if (log)
    log("adjusting the rig: " + std::to_string(cams.size()) + " cameras, " + std::to_string(views.size()) + " views, every corner at once");
  const BundleReport ba = adjust_rig(rig, views, target, sightings);
  if (log) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "rig reprojection %.3f px after %d iterations%s%s", ba.rms_px, ba.iterations,
                  ba.converged ? "" : " (not converged: the iteration cap)",
                  ba.rejected ? (", " + std::to_string(ba.rejected) + " misdetected corner(s) dropped").c_str() : "");
    log(buf);
  }
  return calibration_result(rig, cams, ba);
}

}  // namespace facerig
