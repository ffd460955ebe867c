// Python bindings (pybind11): parameters, planning, tracking and the controller step, with numpy arrays.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "quadjoule/io/controller_yaml.hpp"
#include "quadjoule/io/params_yaml.hpp"
#include "quadjoule/plan/plan_io.hpp"
#include "quadjoule/replan/replan.hpp"
#include "quadjoule/sim/closed_loop.hpp"

namespace py = pybind11;
using namespace quadjoule;

namespace {
py::array_t<double> to_numpy(const Table& t) {
  py::array_t<double> a({static_cast<py::ssize_t>(t.rows()), static_cast<py::ssize_t>(t.columns().size())});
  auto m = a.mutable_unchecked<2>();
  for (std::size_t r = 0; r < t.rows(); ++r)
    for (std::size_t c = 0; c < t.columns().size(); ++c) m(r, c) = t.at(r, c);
  return a;
}

struct PyPlan {
  PlanInfo info;
  Trajectory trajectory;
  Params params;  ///< what it was solved on (recorded in the saved files)
};

/// The parameters to fly `plan` on: its own, or `given`, which must equal them (as track --plan --params).
Params flown_on(const PyPlan& plan, const std::optional<Params>& given) {
  return plan_params(std::optional<Params>(plan.params), given, "the plan", "params");
}

}  // namespace

PYBIND11_MODULE(quadjoule, m) {
  m.doc() = "quadjoule: least-energy quadrotor missions, planned and tracked";

  py::class_<Params>(m, "Params", "Vehicle, motor and actuator parameters (SI); defaults are the AscTec Hummingbird")
      .def(py::init<>())
      .def_static("load", [](const std::string& path) { return load_params(path); }, "parameters overridden by a YAML file")
      .def_property_readonly("hover_speed", &Params::hover_speed, "rad/s")
      .def_property_readonly("hover_power", &Params::hover_power, "W, all four motors")
      .def_property_readonly("energy_coefficients", [](const Params& p) { return p.energy_coefficients().c; }, "c1..c6")
      .def_property("mass", [](const Params& p) { return p.vehicle.mass; }, [](Params& p, double v) { p.vehicle.mass = v; }, "kg")
      .def("to_yaml", &params_to_yaml);

  py::class_<PyPlan>(m, "Plan", "A solved plan: status, tf, energy and the trajectory")
      .def_property_readonly("status", [](const PyPlan& p) { return std::string(to_string(p.info.status)); })
      .def_property_readonly("message", [](const PyPlan& p) { return p.info.message; })
      .def_property_readonly("tf", [](const PyPlan& p) { return p.info.tf; }, "s")
      .def_property_readonly("energy", [](const PyPlan& p) { return p.info.energy; }, "J")
      .def_property_readonly("nodes", [](const PyPlan& p) { return p.info.nodes; })
      .def_property_readonly("mesh_error", [](const PyPlan& p) { return p.info.mesh_error; })
      .def("state", [](const PyPlan& p, double t) { return Eigen::VectorXd(p.trajectory.state(t)); },
           "16 states at t: x y z, xdot ydot zdot, phi theta psi, p q r, O1..O4")
      .def("table", [](const PyPlan& p, double dt) { return to_numpy(plan_table(p.trajectory, dt)); }, py::arg("dt") = 0.01,
           "samples every dt: columns as plan_columns()")
      .def("save", [](const PyPlan& p, const std::string& dir) { write_plan(dir, PlanResult{p.info, p.trajectory}, Mission{}, PlannerSettings{}, p.params); },
           "write plan.json, plan.csv, plan_trajectory.json into dir");
  m.def("plan_columns", &plan_columns);
  m.def("track_columns", &track_columns);

  m.def(
      "plan",
      [](const Params& params, std::vector<double> start, std::vector<double> goal, std::optional<double> final_time,
         double tolerance, std::optional<std::string> mission_file) {
        Mission mission = mission_file ? load_mission(*mission_file) : Mission{};
        if (start.size() == 3) mission.start = Vec3(start[0], start[1], start[2]);
        if (goal.size() == 3) mission.goal = Vec3(goal[0], goal[1], goal[2]);
        if (final_time) mission.final_time = *final_time;
        PlannerSettings s;
        s.mesh_tolerance = tolerance;
        py::gil_scoped_release release;
        const PlanResult r = plan_mission(params, mission, s);
        return PyPlan{r.info, r.trajectory, params};
      },
      py::arg("params") = Params{}, py::arg("start") = std::vector<double>{}, py::arg("goal") = std::vector<double>{},
      py::arg("final_time") = std::nullopt, py::arg("tolerance") = 1e-6, py::arg("mission_file") = std::nullopt,
      "least-energy plan (free final time unless final_time is given)");

  m.def(
      "track",
      [](const PyPlan& plan, const std::string& preset_name, std::optional<std::string> controller_file, std::optional<Params> given,
         std::optional<Params> plant) {
        const Params params = flown_on(plan, given);
        ControllerSettings s = preset(preset_name);
        if (controller_file) s = load_controller(*controller_file, s);
        TrackResult r;
        {
          py::gil_scoped_release release;
          r = track_plan(plant ? *plant : params, params, s, plan.trajectory, plan.info.energy);
        }
        py::dict out;
        out["metrics"] = py::module_::import("json").attr("loads")(r.metrics.to_json().dump());
        out["series"] = to_numpy(r.series);
        out["columns"] = r.series.columns();
        return out;
      },
      py::arg("plan"), py::arg("preset") = "default", py::arg("controller_file") = std::nullopt, py::arg("params") = std::nullopt,
      py::arg("plant") = std::nullopt,
      "fly the plan in closed loop (on the parameters it was solved on; params, if given, must equal them); returns metrics and the per-step series");

  py::class_<FlightReplanner>(m, "Replanner", "Re-planning in flight on a worker thread: request, poll, switch (docs/replan.md)")
      .def(py::init([](const PyPlan& plan, std::optional<Params> given, std::optional<std::string> mission_file) {
             auto current = std::make_shared<const Trajectory>(plan.trajectory);
             Mission mission = mission_file ? load_mission(*mission_file) : FlightReplanner::mission_of(*current);
             return std::make_unique<FlightReplanner>(flown_on(plan, given), std::move(current), std::move(mission));
           }),
           py::arg("plan"), py::arg("params") = std::nullopt, py::arg("mission_file") = std::nullopt)
      .def(
          "request",
          [](FlightReplanner& r, const Eigen::Vector3d& position, const Eigen::Vector3d& velocity, const Eigen::Vector3d& euler,
             const Eigen::Vector3d& body_rate, const Eigen::Vector4d& rotor_speed, double tau, double tau_switch,
             std::optional<Eigen::Vector3d> wind) {
            const std::optional<Vec3> w = wind ? std::optional<Vec3>(Vec3(*wind)) : std::nullopt;
            return r.request(Measurement{position, velocity, euler, body_rate, rotor_speed}, tau, tau_switch, w);
          },
          py::arg("position"), py::arg("velocity"), py::arg("euler"), py::arg("body_rate"), py::arg("rotor_speed"), py::arg("tau"),
          py::arg("tau_switch"), py::arg("wind") = std::nullopt,
          "start a re-plan from the measurement at tau (the current plan's clock) for a plan that starts at tau_switch; False when busy")
      .def(
          "poll",
          [](FlightReplanner& r) -> std::string {
            std::string why;
            switch (r.poll(nullptr, &why)) {
              case FlightReplanner::Poll::Idle: return "idle";
              case FlightReplanner::Poll::Solving: return "solving";
              case FlightReplanner::Poll::Ready: return "ready";
              case FlightReplanner::Poll::Failed: return "failed: " + why;
            }
            return "idle";
          },
          "never blocks: idle, solving, ready or 'failed: REASON'")
      .def("switch", &FlightReplanner::switch_to, py::arg("controller"),
           "hand the ready plan to the controller (its next step tracks the plan's start); the plan's clock restarts")
      .def_property_readonly("plan_duration", [](const FlightReplanner& r) { return r.current().duration(); });

  py::class_<Controller>(m, "Controller", "The cascade controller, stepped by hand")
      .def(py::init([](const PyPlan& plan, const std::string& preset_name, std::optional<Params> given) {
             const ControllerSettings s = preset(preset_name);
             return Controller(flown_on(plan, given), s, make_reference(plan.trajectory, s.Ts, s.horizon + 2));
           }),
           py::arg("plan"), py::arg("preset") = "default", py::arg("params") = std::nullopt)
      .def_property_readonly("sample_time", [](const Controller& c) { return c.settings().Ts; })
      .def("reset", &Controller::reset)
      .def(
          "step",
          [](Controller& c, const Eigen::Vector3d& position, const Eigen::Vector3d& velocity, const Eigen::Vector3d& euler,
             const Eigen::Vector3d& body_rate, const Eigen::Vector4d& rotor_speed) {
            Measurement mm{position, velocity, euler, body_rate, rotor_speed};
            const ControlOutput o = c.step(mm);
            py::dict out;
            out["rotor_speed_cmd"] = Eigen::Vector4d(o.rotor_speed_cmd);
            out["wrench"] = Eigen::Vector4d(o.wrench);
            out["status"] = static_cast<int>(o.status);
            return out;
          },
          py::arg("position"), py::arg("velocity"), py::arg("euler"), py::arg("body_rate"), py::arg("rotor_speed"));
}
