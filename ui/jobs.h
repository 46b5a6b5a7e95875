// One long job at a time off the UI thread, with progress, cancel and a result handed
// back to the UI thread (ImGui's rule: only the UI thread touches application state).
#pragma once
#include <atomic>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

namespace facerig::ui {

class BackgroundJob {
 public:
  ~BackgroundJob() {
    cancel_ = true;
    if (thread_.joinable()) thread_.join();
  }
  bool busy() const { return running_; }
  // work(job) runs on a worker thread and returns what to do on the UI thread when done.
  bool start(const std::string& label, std::function<std::function<void()>(BackgroundJob&)> work) {
    if (running_) return false;
    if (thread_.joinable()) thread_.join();
    label_ = label;
    cancel_ = false;
    progress_ = 0;
    error_.clear();
    finish_ = nullptr;
    running_ = true;
    thread_ = std::thread([this, work = std::move(work)] {
      std::function<void()> done;
      std::string err;
      try {
        done = work(*this);
      } catch (const std::exception& e) { err = e.what(); }
      std::lock_guard<std::mutex> lock(mu_);
      finish_ = std::move(done);
      error_ = err;
      running_ = false;
      finished_ = true;
    });
    return true;
  }
  // Called every UI frame: runs the finished job's UI-side step once; returns its error.
  std::string poll() {
    if (!finished_) return "";
    std::lock_guard<std::mutex> lock(mu_);
    finished_ = false;
    if (finish_ && !cancel_) finish_();
    finish_ = nullptr;
    return cancel_ ? "" : error_;  // a cancelled job's "cancelled" is no error to show
  }
  void set_progress(double p, const std::string& what = "") {
    progress_ = p;
    if (!what.empty()) {
      std::lock_guard<std::mutex> lock(mu_);
      detail_ = what;
    }
  }
  double progress() const { return progress_; }
  std::string detail() {
    std::lock_guard<std::mutex> lock(mu_);
    return detail_;
  }
  const std::string& label() const { return label_; }
  void cancel() { cancel_ = true; }
  bool cancelled() const { return cancel_; }
  const std::atomic<bool>* cancel_flag() const { return &cancel_; }

 private:
  std::thread thread_;
  std::atomic<bool> running_{false}, finished_{false}, cancel_{false};
  std::atomic<double> progress_{0};
  std::mutex mu_;
  std::string label_, detail_, error_;
  std::function<void()> finish_;
};

}  // namespace facerig::ui
