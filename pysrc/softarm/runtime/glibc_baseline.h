/*
 * glibc_baseline.h -- bind the libm functions whose default symbol version
 * is newer than glibc 2.17 (the manylinux2014 baseline) to their
 * GLIBC_2.2.5 versions, so that the linux64 binary loads on glibc 2.17 and
 * later (RHEL/CentOS 7, Ubuntu 18.04, older cluster nodes).
 *
 * glibc 2.29 gave exp, exp2, log, log2 and pow new default versions that
 * drop the SVID error-handling wrapper; the GLIBC_2.2.5 entry points are the
 * same functions behind that wrapper, which on glibc >= 2.27 returns the
 * same value (only errno handling differs, and the runtime never reads
 * errno). A binary built on a newer glibc therefore computes what it
 * computed before, bit for bit, on the machine it was built on; on an older
 * glibc it calls that glibc's own implementation (see docs/runtime.md).
 *
 * Include it in every C file that calls these functions (model.h does; the
 * exporter adds it to the CasADi-generated file). It acts only when
 * SOFTARM_GLIBC_BASELINE is defined (the exporter's linux64 build defines
 * it) and only on x86_64 glibc: a versioned reference must be resolved at
 * link time, so the build must link libm (-lm), which a generic rebuild from
 * sources/ (FMPy's CMake project, for instance) does not do. Such a rebuild
 * makes a binary for the glibc of the machine that builds it.
 */
#ifndef SOFTARM_GLIBC_BASELINE_H
#define SOFTARM_GLIBC_BASELINE_H

#include <math.h> /* defines __GLIBC__ through features.h */

#if defined(SOFTARM_GLIBC_BASELINE) && defined(__GLIBC__) && defined(__x86_64__) && \
    defined(__ELF__)
__asm__(".symver exp,exp@GLIBC_2.2.5");
__asm__(".symver exp2,exp2@GLIBC_2.2.5");
__asm__(".symver log,log@GLIBC_2.2.5");
__asm__(".symver log2,log2@GLIBC_2.2.5");
__asm__(".symver pow,pow@GLIBC_2.2.5");
#endif

#endif /* SOFTARM_GLIBC_BASELINE_H */
