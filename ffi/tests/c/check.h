/* The checks the C tests share: CHECK counts a failure and prints it with the last error,
 * EXPECT and OK compare a call's status, S passes a string literal as (pointer, length). */
#ifndef TH_TEST_CHECK_H
#define TH_TEST_CHECK_H

#include <stdio.h>
#include <string.h>

#include "talkinghead.h"

static int failures = 0;

/* Prints a failed check with the calling thread's last error. */
static void check_failed(const char *file, int line, const char *cond) {
  char m[512];
  if (th_last_error_message(m, sizeof m, NULL) != TH_STATUS_OK) m[0] = '\0';
  fprintf(stderr, "%s:%d: check failed: %s (last error: %s)\n", file, line, cond, m);
  failures++;
}

#define CHECK(cond)                                         \
  do {                                                      \
    if (!(cond)) check_failed(__FILE__, __LINE__, #cond);   \
  } while (0)

#define EXPECT(call, status) CHECK((call) == (status))
#define OK(call) EXPECT(call, TH_STATUS_OK)
#define S(str) (str), strlen(str)

#endif
