#pragma once
/// \file
/// The plastic zone of an FE model's Gauss points (DESIGN.md §6, the outputs of
/// a track run), as the track and the FEM-only models report it in their
/// summaries: V_p = sum of w_q |J_q| over the Gauss points q whose accumulated
/// equivalent plastic strain exceeds a threshold, its depth below a top face,
/// and apart the volume of every point that yielded at all (a strain of 1e-9
/// is yielding too, but no plastic zone one would draw).

#include <trackbed/continuum/model.hpp>

#include <Eigen/Core>

#include <vector>

namespace trackbed::app {

/// What plastic_zone() measures.
struct PlasticZone {
  double volume = 0.0;          ///< V_p: sum of w_q |J_q| over points above the threshold [m^3]
  double depth = 0.0;           ///< deepest such point below the top face, z_top - z_q [m]; >= 0
  double yielded_volume = 0.0;  ///< sum of w_q |J_q| over points with eq. plastic strain > 0 [m^3]
};

/// The plastic zone of `model`'s committed Gauss points (material_points()).
/// `gauss_volume` [m^3] and `gauss_position` [m] are the model's
/// gauss_point_volumes() and gauss_point_positions() (passed in: callers keep
/// them); `threshold` [-] the equivalent plastic strain a point must exceed
/// (output.plastic_strain_threshold); `top_z` [m] the face the depth is
/// measured down from; `block` >= 0 counts that element block's points only
/// (mesh().block_names order), -1 all. The sums run in Gauss-point order.
[[nodiscard]] PlasticZone plastic_zone(const continuum::Model& model,
                                       const std::vector<double>& gauss_volume,
                                       const std::vector<Eigen::Vector3d>& gauss_position,
                                       double threshold, double top_z, int block = -1);

}  // namespace trackbed::app
