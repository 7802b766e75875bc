#pragma once
/// \file
/// A packed bed (granular::BallastPack) as the app caches it between the two
/// halves of a track section's pour: the layer under the sleepers
/// (granular::pack_crib_layer), from which the cribs are poured
/// (granular::pack_cribs_on) by this run or a later one. Every field of the
/// clumps and of the report is written, bit for bit; the templates are not:
/// they are the library's shapes at the stone's density, made again on reading
/// as pack_ballast makes them.

#include <trackbed/core/binary_io.hpp>
#include <trackbed/granular/ballast_pack.hpp>
#include <trackbed/granular/template_library.hpp>

namespace trackbed::app {

/// Appends `pack`'s clumps and report to `w`.
void write_ballast_pack(core::ByteWriter& w, const granular::BallastPack& pack);

/// Reads what write_ballast_pack wrote, with the templates of `library`'s
/// shapes at `density` [kg/m^3] (the stone's: pack_ballast's templates). Throws
/// std::runtime_error (ByteReader's, naming its file) for a truncated record.
granular::BallastPack read_ballast_pack(core::ByteReader& r,
                                        const granular::TemplateLibrary& library, double density);

}  // namespace trackbed::app
