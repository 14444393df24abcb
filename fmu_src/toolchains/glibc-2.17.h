/* The glibc baseline of the Linux FMU binaries: glibc 2.17 (manylinux2014; RHEL/CentOS 7).
 *
 * glibc gave these math functions new symbol versions after 2.17 (2.23: lgamma; 2.27: the
 * float exp/log/pow; 2.29: exp, exp2, log, log2, pow; 2.32: exp10f; 2.35: hypot). A
 * binary linked on a newer glibc asks for the new version (pow@GLIBC_2.29) and does not load
 * where it is missing (RHEL 8 has 2.28, Ubuntu 18.04 2.27). `.symver` binds each reference of
 * the translation unit to the version glibc 2.17 has, the one a build on glibc 2.17 would get:
 * GLIBC_2.2.5 (the x86_64 ABI's first) and GLIBC_2.17 (aarch64's first). On the glibc here the
 * two versions of pow/exp/log compute the same (the old one is a wrapper around the same code
 * that adds the SVID error handling): the FMUs' results are bitwise those of the unpinned build.
 *
 * fmu_src/CMakeLists.txt force-includes this file (-include) into every FMU binary's
 * translation units when the target's C library is glibc (SR_GLIBC_BASELINE, on by default);
 * it is not part of the source FMU, whose build is the importer's. A function used later that
 * has no version at or below 2.17 cannot be pinned: validation/fmu/glibc_baseline.py (run by
 * every build and by tests/test_glibc_baseline.py) names it. The list is glibc 2.36's: every
 * libm function whose default version is above 2.17 while an older version exists, the same on
 * both architectures. A reference the translation unit does not make adds nothing to the
 * binary. */
#ifndef SR_GLIBC_2_17_H
#define SR_GLIBC_2_17_H

#if defined(__x86_64__)
#define SR_GLIBC_OLDEST "GLIBC_2.2.5"
#elif defined(__aarch64__)
#define SR_GLIBC_OLDEST "GLIBC_2.17"
#else
#error "glibc-2.17.h knows the symbol versions of x86_64 and aarch64 only"
#endif

#define SR_GLIBC_PIN(f) __asm__(".symver " #f "," #f "@" SR_GLIBC_OLDEST)

SR_GLIBC_PIN(exp);
SR_GLIBC_PIN(exp2);
SR_GLIBC_PIN(log);
SR_GLIBC_PIN(log2);
SR_GLIBC_PIN(pow);
SR_GLIBC_PIN(expf);
SR_GLIBC_PIN(exp2f);
SR_GLIBC_PIN(logf);
SR_GLIBC_PIN(log2f);
SR_GLIBC_PIN(powf);
SR_GLIBC_PIN(exp10f);
SR_GLIBC_PIN(hypot);
SR_GLIBC_PIN(hypotf);
SR_GLIBC_PIN(lgamma);
SR_GLIBC_PIN(lgammaf);
SR_GLIBC_PIN(lgammal);

#undef SR_GLIBC_PIN
#undef SR_GLIBC_OLDEST

#endif
