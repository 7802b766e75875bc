# trackbed_native_arch(<target>): with TRACKBED_NATIVE_ARCH (default ON) compiles the
# target for the build machine's instruction set (-march=native: AVX2/AVX-512 and FMA
# where the CPU has them), PRIVATE, if the compiler accepts the flag. The DEM pair loop
# runs its contact law packed over batches of contacts (libs/granular/src/engine_forces.cpp)
# and is about 1.4x faster on one thread with AVX-512 than with the x86-64 baseline
# (SSE2). EIGEN_MAX_ALIGN_BYTES=16 keeps Eigen's object layout and heap alignment those
# of an SSE2 build, so that code built without the flag (tests, apps, an installed
# package's consumers) can share Eigen objects with the library. -ffp-contract=off
# keeps a * b + c rounded twice, as in the baseline build: no fused multiply-adds, so
# the results are those of the baseline build of the same source (FMA contraction
# changed the rounding, and a settling test's late spin crossed its bound); the packed
# loops keep nearly all of their speed without FMA (measured).
# Packagers and anyone building binaries for other machines: configure with
# -DTRACKBED_NATIVE_ARCH=OFF (the binaries would otherwise need the build CPU's
# instruction set).
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=native TRACKBED_HAVE_MARCH_NATIVE)

function(trackbed_native_arch target)
  if(TRACKBED_NATIVE_ARCH AND TRACKBED_HAVE_MARCH_NATIVE)
    target_compile_options(${target} PRIVATE -march=native -ffp-contract=off)
    target_compile_definitions(${target} PRIVATE EIGEN_MAX_ALIGN_BYTES=16)
  endif()
endfunction()
