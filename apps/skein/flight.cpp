#include "flight.h"

#include <fmt/format.h>

#include <cstdlib>
#include <iterator>

#include "output.h"

namespace fs = std::filesystem;

namespace skein::cli {
namespace {

/// Whether an executable `name` is on PATH.
bool on_path(const std::string& name) {
  const char* path = std::getenv("PATH");
  if (!path) return false;
  std::string dirs = path;
  for (std::size_t begin = 0; begin <= dirs.size();) {
    const std::size_t end = std::min(dirs.find(':', begin), dirs.size());
    const fs::path candidate = fs::path(dirs.substr(begin, end - begin)) / name;
    std::error_code ec;
    if (end > begin && fs::is_regular_file(candidate, ec) && ::access(candidate.c_str(), X_OK) == 0) return true;
    begin = end + 1;
  }
  return false;
}

/// One step of the film in the world frame (see flight.h).
struct FilmStep {
  int k = 0;
  double t_s = 0.0;
  Vec user;                                   ///< the user's position (the frame's origin)
  const Points* truth = nullptr;              ///< D × N, or null (a log)
  const Points* estimate = nullptr;           ///< D × N
  const Eigen::MatrixXd* covariance = nullptr;///< D·D × N world covariances, or null / empty
  const Points* target = nullptr;             ///< D × N
  double formation_rmse_m = -1.0;             ///< < 0: none
};

std::string rows(const FilmStep& f) {
  std::string out;
  auto it = std::back_inserter(out);
  const Eigen::Index dim = f.user.size();
  const Eigen::Index n = f.estimate->cols();
  const std::string rmse = f.formation_rmse_m >= 0.0 ? fmt::format("{}", f.formation_rmse_m) : "";
  const std::string none_cov(dim == 2 ? 3 + 3 : 6 + 3, ',');
  // The user: truth and estimate its position, no covariance, no target.
  fmt::format_to(it, "{},{},0", f.k, f.t_s);
  for (int pass = 0; pass < 2; ++pass)
    for (Eigen::Index d = 0; d < dim; ++d)
      if (pass == 0 && !f.truth) out += ',';
      else fmt::format_to(it, ",{}", f.user[d]);
  out += none_cov;
  out += std::string(static_cast<std::size_t>(dim), ',');
  fmt::format_to(it, ",{}\n", rmse);
  const bool cov = f.covariance && f.covariance->size() > 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    fmt::format_to(it, "{},{},{}", f.k, f.t_s, i + 1);
    for (Eigen::Index d = 0; d < dim; ++d)
      if (f.truth) fmt::format_to(it, ",{}", (*f.truth)(d, i));
      else out += ',';
    for (Eigen::Index d = 0; d < dim; ++d) fmt::format_to(it, ",{}", (*f.estimate)(d, i));
    if (cov) {
      const Eigen::Map<const Eigen::MatrixXd> c(f.covariance->col(i).data(), dim, dim);
      fmt::format_to(it, ",{},{},{}", c(0, 0), c(0, 1), c(1, 1));
      if (dim == 3) fmt::format_to(it, ",{},{},{}", c(0, 2), c(1, 2), c(2, 2));
      const Ellipse e = sigma_ellipse(c.topLeftCorner<2, 2>());
      fmt::format_to(it, ",{},{},{}", e.major_m, e.minor_m, e.angle_rad);
    } else {
      out += none_cov;
    }
    for (Eigen::Index d = 0; d < dim; ++d) fmt::format_to(it, ",{}", (*f.target)(d, i));
    fmt::format_to(it, ",{}\n", rmse);
  }
  return out;
}

}  // namespace

std::string flight_header(int dimension) {
  return dimension == 2 ? "k,t_s,uav,x,y,x_est,y_est,cov_xx,cov_xy,cov_yy,sigma_major_m,sigma_minor_m,"
                          "ellipse_angle_rad,x_target,y_target,formation_rmse_m\n"
                        : "k,t_s,uav,x,y,z,x_est,y_est,z_est,cov_xx,cov_xy,cov_yy,cov_xz,cov_yz,cov_zz,sigma_major_m,"
                          "sigma_minor_m,ellipse_angle_rad,x_target,y_target,z_target,formation_rmse_m\n";
}

FilmFrames::FilmFrames(int every) : every_(every > 0 ? every : 1), doubling_(every <= 0) {}

void FilmFrames::add(int k, std::string rows) {
  last_k_ = k;
  if (k % every_ != 0) {
    last_rows_ = std::move(rows);
    return;
  }
  last_rows_.clear();
  kept_[k] = std::move(rows);
  if (doubling_ && static_cast<int>(kept_.size()) > kFilmFrames + 1) {
    every_ *= 2;
    std::erase_if(kept_, [&](const auto& frame) { return frame.first % every_ != 0; });
  }
}

std::string FilmFrames::csv(int dimension) const {
  std::string out = flight_header(dimension);
  for (const auto& [k, rows] : kept_) out += rows;
  if (!kept_.contains(last_k_)) out += last_rows_;
  return out;
}

int FilmFrames::frames() const { return static_cast<int>(kept_.size()) + (last_k_ >= 0 && !kept_.contains(last_k_)); }

std::string flight_csv(const Trajectory& t, const Scenario& s, int every) {
  const int steps = static_cast<int>(t.truth.size()) - 1;
  const int stride = every > 0 ? every : std::max(1, (steps + kFilmFrames - 1) / kFilmFrames);
  FilmFrames film(stride);
  const double dt = s.control.dt;
  for (int k = 0; k <= steps; ++k) {
    if (k % stride != 0 && k != steps) continue;
    FilmStep f;
    f.k = k;
    f.t_s = k * dt;
    f.user = t.user[k];
    f.truth = &t.truth[k];
    f.estimate = &t.estimate[k];
    f.covariance = t.covariance.empty() ? nullptr : &t.covariance[k];
    f.target = &t.target[k];
    f.formation_rmse_m = t.formation_rmse_m[k];
    film.add(k, rows(f));
  }
  return film.csv(s.dimension);
}

std::string flight_rows(const EpochEstimate& e, const Scenario& s) {
  const Eigen::Index dim = e.estimate.rows();
  const Eigen::Index n = e.estimate.cols() - 1;
  const Points estimate = e.frame.to_world(e.estimate).rightCols(n);
  const Points target = e.frame.to_world(s.target);
  Eigen::MatrixXd cov(dim * dim, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::MatrixXd& c = e.covariance[static_cast<std::size_t>(i)];
    if (c.size() == 0) {
      cov.resize(0, 0);
      break;
    }
    const Eigen::MatrixXd w = e.frame.covariance_to_world(c);
    cov.col(i) = Eigen::Map<const Eigen::VectorXd>(w.data(), w.size());
  }
  FilmStep f;
  f.k = e.k;
  f.t_s = e.t_s;
  f.user = e.frame.origin;
  f.estimate = &estimate;
  f.covariance = &cov;
  f.target = &target;
  return rows(f);
}

void plot_flight(const fs::path& csv, const Scenario& s, const std::string& title) {
  std::vector<std::string> args{csv.string(), (csv.parent_path() / "flight.gif").string(), "--obstacles",
                                obstacles_arg(s.obstacles), "--fps", std::to_string(kFilmFps), "--title", title};
  if (on_path("ffmpeg")) {
    args.push_back("--mp4");
    args.push_back((csv.parent_path() / "flight.mp4").string());
  }
  run_plot("flight", args);
}

}  // namespace skein::cli
