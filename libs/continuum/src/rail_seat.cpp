#include "trackbed/continuum/rail_seat.hpp"
#include "trackbed/continuum/rail_section.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace trackbed::continuum {

namespace {
void require(bool ok, const char* what, double value, const char* range) {
  if (!ok) throw std::invalid_argument(fmt::format("{} = {} must be {}", what, value, range));
}
}  // namespace

void RailSection::validate() const {
  require(youngs_modulus > 0.0, "rail section: youngs_modulus E [Pa]", youngs_modulus,
          "> 0 (rail steel: 210e9)");
  require(second_moment > 0.0, "rail section: second_moment I_y [m^4]", second_moment,
          "> 0 (UIC60: 3.055e-5; note cm^4 = 1e-8 m^4)");
  require(area > 0.0, "rail section: area A [m^2]", area,
          "> 0 (UIC60: 76.70e-4; note cm^2 = 1e-4 m^2)");
  require(mass_per_length > 0.0, "rail section: mass_per_length [kg/m]", mass_per_length,
          "> 0 (UIC60: 60.21)");
}

void RailPad::validate() const {
  require(stiffness > 0.0, "rail pad: stiffness k_pad [N/m]", stiffness,
          "> 0 (a studded rubber pad: about 1.2e8)");
  require(damping >= 0.0, "rail pad: damping c_pad [N s/m]", damping, ">= 0");
}

void SleeperSupport::validate() const {
  require(mass > 0.0, "sleeper support: mass m_s [kg]", mass,
          "> 0 (half a concrete sleeper: about 150)");
  require(stiffness > 0.0, "sleeper support: stiffness k_s [N/m]", stiffness,
          "> 0 (ballast under one rail seat: about 4e7)");
  require(damping >= 0.0, "sleeper support: damping c_s [N s/m]", damping, ">= 0");
}

SleeperSupport support_for_equivalent_stiffness(const RailPad& pad, double equivalent_stiffness,
                                                double mass, double damping) {
  pad.validate();
  if (!(equivalent_stiffness > 0.0 && equivalent_stiffness < pad.stiffness))
    throw std::invalid_argument(fmt::format(
        "rail seat: equivalent stiffness k_eq = {} N/m must lie in (0, k_pad = {} N/m): the seat "
        "is the pad in series with its support (the track's modulus times the sleeper spacing: "
        "50e6 N/m^2 x 0.6 m = 3e7 N/m)",
        equivalent_stiffness, pad.stiffness));
  SleeperSupport s;
  s.mass = mass;
  s.stiffness = pad.stiffness * equivalent_stiffness / (pad.stiffness - equivalent_stiffness);
  s.damping = damping;
  s.validate();
  return s;
}

}  // namespace trackbed::continuum
