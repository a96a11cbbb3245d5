// Force-included (g++ -include) when tools/audit_metrics.py builds MiddEval3's evaldisp.cpp
// (ours; the SDK is a public copy outside the project, never committed). evaldisp prints its
// figures with "%6.2f"; this macro routes its printf through a function that prints the same
// float arguments with 9 significant digits instead, so the audit can compare to 0.01 pp without
// the SDK's display rounding. Nothing else about evaldisp changes.
#pragma once
#include <cstdarg>
#include <cstdio>
#include <string>

inline int AuditPrecisePrintf(const char* format, ...) {
  std::string precise;
  for (const char* p = format; *p; ++p) {
    if (*p == '%' && p[1] != '%') {
      const char* q = p + 1;
      while (*q && std::string("0123456789.-+ ").find(*q) != std::string::npos) ++q;
      if (*q == 'f') {
        precise += "%.9g";
        p = q;
        continue;
      }
    }
    precise += *p;
  }
  va_list args;
  va_start(args, format);
  const int n = std::vprintf(precise.c_str(), args);
  va_end(args);
  return n;
}
#define printf AuditPrecisePrintf
