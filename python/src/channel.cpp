// cas.channel's compiled half: the channel tools of cas/channel_fit.hpp on
// arrays. The scenario (base station, workspace, estimator, threshold) is
// made by cas/channel.py.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>

#include "cas/channel_fit.hpp"
#include "cas/config.hpp"

namespace py = pybind11;

namespace {

using Points = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::vector<cas::Point2> points(const Points& xy, const char* what) {
  if (xy.ndim() != 2 || xy.shape(1) != 2)
    throw py::value_error(std::string(what) + ": expected an (n, 2) array of x_m, y_m");
  std::vector<cas::Point2> out(static_cast<std::size_t>(xy.shape(0)));
  for (py::ssize_t i = 0; i < xy.shape(0); ++i) out[i] = {xy.at(i, 0), xy.at(i, 1)};
  return out;
}

std::vector<double> values(const Points& v, const char* what) {
  if (v.ndim() != 1) throw py::value_error(std::string(what) + ": expected a 1-D array");
  return std::vector<double>(v.data(), v.data() + v.size());
}

}  // namespace

void bind_channel(py::module_& m) {
  m.def(
      "channel_fit",
      [](const cas::Scenario& s, const Points& xy, const Points& power) {
        const auto pos = points(xy, "xy_m");
        const auto val = values(power, "power_db");
        cas::ChannelFit f;
        {
          py::gil_scoped_release release;
          f = cas::fit_channel(s, pos, val);
        }
        py::dict d;
        d["K_db"] = f.params.K_db, d["n_pl"] = f.params.n_pl, d["xi_db"] = f.params.xi_db;
        d["beta_m"] = f.params.beta_m, d["omega_db"] = f.params.omega_db;
        d["samples"] = f.samples, d["estimator"] = f.estimator, d["sites"] = f.sites;
        if (f.repeat_noise_db >= 0) d["repeat_noise_db"] = f.repeat_noise_db;
        if (f.estimator == "ml") {
          // The posterior's spread, as cas_channel fit prints it (intervals as [lo, hi] lists).
          auto interval = [](const cas::Interval& i) {
            py::list l;
            l.append(i.lo), l.append(i.hi);
            return l;
          };
          d["fit_samples"] = f.fit_samples, d["predictive"] = s.assessment.predictive, d["K_db_sd"] = f.K_sd;
          if (std::isfinite(f.n_pl_sd)) d["n_pl_sd"] = f.n_pl_sd;
          d["xi_db_ci95"] = interval(f.xi_ci), d["beta_m_ci95"] = interval(f.beta_ci);
          d["omega_db_ci95"] = interval(f.omega_ci);
        }
        return d;
      },
      py::arg("scenario"), py::arg("xy_m"), py::arg("power_db"));
  m.def(
      "channel_predict",
      [](const cas::Scenario& s, const Points& xy, const Points& power, const Points& queries, bool true_params) {
        const auto pos = points(xy, "samples' xy_m");
        const auto val = values(power, "samples' power_db");
        const auto q = points(queries, "queries");
        std::vector<cas::PointPrediction> p;
        {
          py::gil_scoped_release release;
          p = cas::predict_channel(s, pos, val, q, true_params);
        }
        py::array_t<double> mean(p.size()), sd(p.size()), pc(p.size());
        for (std::size_t i = 0; i < p.size(); ++i)
          mean.mutable_at(i) = p[i].mean_db, sd.mutable_at(i) = p[i].std_db, pc.mutable_at(i) = p[i].p_connected;
        return py::make_tuple(mean, sd, pc);
      },
      py::arg("scenario"), py::arg("xy_m"), py::arg("power_db"), py::arg("queries"), py::arg("true_params"));
}
