#include "skein/bounds/posterior_crlb.h"

#include <stdexcept>
#include <string>

#include "bounds/fisher.h"
#include "bounds/information_chain.h"

namespace skein {

struct PosteriorCrlb::Sparse {
  InformationChain chain;
};

PosteriorCrlb::PosteriorCrlb(const SensorModel& model, const PosteriorCrlbOptions& options)
    : model_(model), options_(options) {}
PosteriorCrlb::~PosteriorCrlb() = default;
PosteriorCrlb::PosteriorCrlb(PosteriorCrlb&&) noexcept = default;
PosteriorCrlb& PosteriorCrlb::operator=(PosteriorCrlb&&) noexcept = default;

void PosteriorCrlb::reset() {
  started_ = false;
  sparse_.reset();
  trace_ = -1.0;
}

double PosteriorCrlb::update(const Points& truth, const std::vector<Link>& links, std::optional<double> process_sigma_m) {
  const double sigma = process_sigma_m.value_or(options_.actuation_noise_m);
  const double floor = 1.0 / (options_.sigma_max_m * options_.sigma_max_m);
  if (!started_) {
    gauge_ = Gauge::anchor_free(static_cast<int>(truth.rows()), static_cast<int>(truth.cols()));
    const bool go_sparse = takes_sparse_path(options_.solver, gauge_.size, options_.sparse_min_parameters,
                                             links.size(), static_cast<int>(truth.cols()));
    if (go_sparse) {
      sparse_ = std::make_unique<Sparse>();
      return update_sparse(truth, links, sigma);
    }
    information_ = fisher_information(truth, links, model_, gauge_);
    started_ = true;
    return trace_ = spd_inverse(information_, floor).trace();
  }
  if (sparse_) return update_sparse(truth, links, sigma);
  Eigen::MatrixXd prior_cov = spd_inverse(information_, floor);
  prior_cov += process_noise(truth, gauge_, sigma);
  information_ = spd_inverse(prior_cov, floor) + fisher_information(truth, links, model_, gauge_);
  return trace_ = spd_inverse(information_, floor).trace();
}

double PosteriorCrlb::update_sparse(const Points& truth, const std::vector<Link>& links, double sigma) {
  InformationChain& chain = sparse_->chain;
  const double floor = 1.0 / (options_.sigma_max_m * options_.sigma_max_m);
  const double radius = model_.max_range_m + options_.pattern.margin_m;
  auto fail = [](const char* what) { throw std::runtime_error(std::string("posterior CRLB (sparse): ") + what); };
  if (!started_) {
    if (!chain.choose(truth, radius, links, gauge_) ||
        !chain.set_information(sparse_fisher_information(truth, links, model_, gauge_), floor))
      fail("the initial bound cannot be factored");
    started_ = true;
    return trace_ = chain.trace();
  }
  // Links off the pattern: a few are left out of this step; beyond `repattern_fraction` of
  // the links the pattern is chosen again.
  std::vector<Link> kept = links;
  {
    const std::vector<std::size_t> off = chain.off_pattern(links, gauge_);
    if (static_cast<double>(off.size()) > options_.pattern.repattern_fraction * static_cast<double>(links.size())) {
      if (!chain.choose(truth, radius, links, gauge_)) fail("the pattern cannot be chosen again");
    } else if (!off.empty()) {
      std::vector<char> drop(links.size(), 0);
      for (std::size_t l : off) drop[l] = 1;
      kept.clear();
      for (std::size_t l = 0; l < links.size(); ++l)
        if (!drop[l]) kept.push_back(links[l]);
    }
  }
  chain.add_process_noise(sigma, truth, gauge_);
  const Eigen::SparseMatrix<double>& j_pred = chain.predicted_information(gauge_);
  if (!chain.set_information(j_pred, sparse_fisher_information(truth, kept, model_, gauge_), floor))
    fail("the bound cannot be factored");
  return trace_ = chain.trace();
}

}  // namespace skein
