#pragma once
/// \file
/// A track section's pour as the app caches it at its two cache points: the
/// layer under the sleepers (granular::BallastPack from
/// granular::pack_crib_layer), from which the cribs are poured, and the cribs
/// poured and stiffened (granular::CribPour from granular::pour_cribs_on),
/// from which they settle (granular::settle_cribs), by this run or a later
/// one. Every field of the clumps and of the reports is written, bit for bit;
/// the templates are not: they are the library's shapes at the stone's
/// density, made again on reading as pack_ballast makes them.

#include <trackbed/core/binary_io.hpp>
#include <trackbed/granular/ballast_pack.hpp>
#include <trackbed/granular/crib_bed.hpp>
#include <trackbed/granular/template_library.hpp>

namespace trackbed::app {

/// Appends `pack`'s clumps and report to `w`.
void write_ballast_pack(core::ByteWriter& w, const granular::BallastPack& pack);

/// Reads what write_ballast_pack wrote, with the templates of `library`'s
/// shapes at `density` [kg/m^3] (the stone's: pack_ballast's templates). Throws
/// std::runtime_error (ByteReader's, naming its file) for a truncated record.
granular::BallastPack read_ballast_pack(core::ByteReader& r,
                                        const granular::TemplateLibrary& library, double density);

/// Appends `pour`'s clumps, sleepers, reports and scalars to `w`.
void write_crib_pour(core::ByteWriter& w, const granular::CribPour& pour);

/// Reads what write_crib_pour wrote, the templates made as read_ballast_pack
/// makes them. Throws std::runtime_error (ByteReader's, naming its file) for a
/// truncated record.
granular::CribPour read_crib_pour(core::ByteReader& r, const granular::TemplateLibrary& library,
                                  double density);

}  // namespace trackbed::app
