#include "trackbed/granular/boundary.hpp"

#include <stdexcept>

namespace trackbed::granular {
Boundary::~Boundary() = default;
void Boundary::prepare_contacts(const SphereView& /*spheres*/, double /*range*/, int /*parts*/) {}
void Boundary::find_contacts_in(const SphereView& /*spheres*/, double /*range*/, int /*part*/,
                                std::int32_t /*first*/, std::int32_t /*last*/,
                                std::vector<BoundaryContact>& /*out*/) {
  throw std::logic_error("Boundary '" + name() +
                         "': find_contacts_in called, but finds_contacts_by_range() is false");
}
void Boundary::apply_contact_forces_in(int /*part*/, std::span<const BoundaryContact> /*contacts*/,
                                       std::span<const Eigen::Vector3d> /*force*/) {
  throw std::logic_error("Boundary '" + name() +
                         "': apply_contact_forces_in called, but finds_contacts_by_range() is "
                         "false");
}
void Boundary::finish_contact_forces() {}
void Boundary::save_state(std::ostream& /*out*/) const {}
void Boundary::load_state(std::istream& /*in*/) {}
void Boundary::renumber_spheres(std::span<const std::int32_t> /*old_index*/) {}
}  // namespace trackbed::granular
