#include "core/pipeline/build_rig.h"

#include <chrono>
#include <cstdio>

#include "core/error.h"
#include "core/parallel.h"
#include "core/strings.h"

namespace facerig {

namespace fs = std::filesystem;

namespace {

using Progress = std::function<void(const std::string&, double, const std::string&)>;

// Each stage's share of the whole build's progress (markers only when there are images).
struct Shares {
  double markers = 0, registration = 0.55, search = 0.15, training = 0.3;
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Every frame's markers already come from the images (an earlier build's markers stage).
bool markers_in_use(const Session& s) {
  for (const auto& q : s.sequences)
    for (const auto& f : q.frames)
      if (f.markers.rfind("markers-from-images/", 0) != 0) return false;
  return !s.sequences.empty();
}

BuildStage markers_stage(Session& s, const BuildOptions& o, const Progress& say, double share) {
  BuildStage st{"markers", 0, ""};
  const auto t0 = std::chrono::steady_clock::now();
  if (camera_images(s).version == 0) {
    st.summary = "no camera images: the session's own marker files";
  } else if (markers_in_use(s)) {
    st.summary = "from the images, found by an earlier run (kept)";
  } else {
    MarkersFromImagesOptions mo = o.markers;
    mo.use = true;
    const MarkersFromImagesResult r = markers_from_images(s, mo, [&](int d, int t) {
      if (say) say("markers", share * d / std::max(1, t), std::to_string(d) + "/" + std::to_string(t) + " frames");
    });
    long found = 0, missing = 0;
    for (const auto& f : r.frames) found += f.found, missing += f.missing;
    s = read_session(s.dir);  // the frames now point to the new files
    st.summary = std::to_string(r.frames.size()) + " frames from the images: " + std::to_string(found) + " markers found, " +
                 std::to_string(missing) + " missing" + (r.placement.moved ? "; the rig was placed on the scans" : "");
  }
  st.seconds = seconds_since(t0);
  return st;
}

BuildStage registration_stage(const Session& s, const BuildOptions& o, const Progress& say, double base, double share,
                              const std::atomic<bool>* cancel, SessionRegisterReport& report) {
  const auto t0 = std::chrono::steady_clock::now();
  report = register_session(
      s, o.reg,
      [&](int d, int t) {
        if (say) say("registration", base + share * d / std::max(1, t), std::to_string(d) + "/" + std::to_string(t) + " frames");
      },
      cancel);
  if (report.done + report.kept == 0)
    throw Error(s.dir.string(), "registration",
                "no frame could be registered (" + std::to_string(report.failed) + " refused): see registered/report.csv");
  int flagged = 0;
  for (const auto& f : report.frames) flagged += f.status != "failed" && !f.flags.empty();
  BuildStage st{"registration", seconds_since(t0), ""};
  st.summary = std::to_string(report.done) + " frames registered, " + std::to_string(report.kept) + " kept from an earlier run, " +
               std::to_string(flagged) + " flagged, " + std::to_string(report.failed) + " refused";
  return st;
}

// The search options as the checkpoint's fingerprint sees them.
std::string search_description(const SearchOptions& so) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "build v1 truth=%d tolerance=%.6g max_points=%d blocks=%d", so.use_truth ? 1 : 0, so.tolerance,
                so.max_points, so.blocks);
  return buf + (" sequences=" + join(so.sequences, ","));
}

BuildStage search_stage(const Session& s, const BuildOptions& o, const Progress& say, double base, double share,
                        const std::atomic<bool>* cancel, BuildReport& r) {
  const auto t0 = std::chrono::steady_clock::now();
  BuildStage st{"search", 0, ""};
  if (!o.controls.empty()) {
    r.controls = o.controls;
    st.summary = "controls given: " + join(r.controls, ",");
    return st;
  }
  const fs::path checkpoint = o.out.string() + ".search.json";
  const std::string fingerprint = search_fingerprint(s, search_description(o.search));
  r.controls = load_search_checkpoint(checkpoint, fingerprint);
  if (!r.controls.empty()) {
    st.summary = "chosen by an earlier run's search (kept): " + join(r.controls, ",");
    st.seconds = seconds_since(t0);
    return st;
  }
  const SearchResult res = search_controls(
      s, o.search,
      [&](int d, int t) {
        if (say) say("search", base + share * d / std::max(1, t), std::to_string(d) + "/" + std::to_string(t) + " combinations");
      },
      cancel);
  r.controls = group_names(s.layout, res.recommended.groups);
  r.searched = true;
  save_search_checkpoint(checkpoint, fingerprint, r.controls);
  char why[200];
  std::snprintf(why, sizeof why, " (%d points, E(H) %.3f mm: the fewest within %.0f %% of the best, %.3f mm with %d)",
                res.recommended.points, res.recommended.error_mm, 100 * o.search.tolerance, res.best.error_mm, res.best.points);
  st.summary = "chose " + join(r.controls, ",") + why;
  st.seconds = seconds_since(t0);
  return st;
}

BuildStage training_stage(const Session& s, const BuildOptions& o, const Progress& say, double base, const std::atomic<bool>* cancel,
                          BuildReport& r) {
  const auto t0 = std::chrono::steady_clock::now();
  TrainOptions to = o.train;
  to.cancel = cancel;
  const RigModel m = train_model(s, controls_from_groups(s.layout, r.controls), to, [&](const std::string& line) {
    if (say) say("training", base, line);
  });
  save_model(o.out, m);
  std::error_code ec;
  fs::remove(o.out.string() + ".search.json", ec);  // the model holds it all now
  r.model = m.summary;
  r.trained = true;
  char buf[200];
  std::snprintf(buf, sizeof buf, "%d frames, %d controls, cross-validation RMS %.3f mm; wrote ", m.summary.frames, m.num_controls(),
                m.summary.cv_rms_mm);
  return {"training", seconds_since(t0), buf + o.out.string()};
}

}  // namespace

BuildReport build_rig(const fs::path& session_dir, const BuildOptions& o, const Progress& progress, const std::atomic<bool>* cancel) {
  if (o.out.empty() && o.reg.shards <= 1) throw Error("", "build", "name the model file to write");
  Session s = read_session(session_dir);
  Shares sh;
  if (camera_images(s).version != 0 && !markers_in_use(s)) sh = {0.3, 0.4, 0.1, 0.2};
  BuildReport r;
  r.stages.push_back(markers_stage(s, o, progress, sh.markers));
  r.stages.push_back(registration_stage(s, o, progress, sh.markers, sh.registration, cancel, r.registration));
  if (o.reg.shards > 1) return r;  // the other shards, then one run over the whole session, go on from here
  const double searched = sh.markers + sh.registration;
  r.stages.push_back(search_stage(s, o, progress, searched, sh.search, cancel, r));
  throw_if_cancelled(cancel, "build");
  r.stages.push_back(training_stage(s, o, progress, searched + sh.search, cancel, r));
  if (progress) progress("done", 1.0, "");
  return r;
}

std::string describe_build(const BuildReport& r) {
  std::string out;
  double total = 0;
  char buf[64];
  for (const auto& st : r.stages) {
    std::snprintf(buf, sizeof buf, "%-13s %7.1f s  ", (st.name + ":").c_str(), st.seconds);
    out += buf + st.summary + "\n";
    total += st.seconds;
  }
  std::snprintf(buf, sizeof buf, "%-13s %7.1f s\n", "total:", total);
  out += buf;
  out += describe_register_report(r.registration);
  if (!r.trained) out += "this shard is registered; once every shard is, run build over the whole session to search and train\n";
  return out;
}

}  // namespace facerig
