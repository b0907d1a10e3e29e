/* The C ABI from C99: misuse returns status codes with messages (engine/capi/tests/frontend.rs
 * builds this with gcc -std=c99 -Wall -Wextra -Werror and runs it). Exit 0 when every call
 * returned what it should. */
#include <stdio.h>
#include <string.h>

#include "regtrack.h"

static int failures = 0;

static void expect(regtrack_status got, regtrack_status want, const char *what) {
  char msg[256];
  regtrack_last_error(msg, sizeof msg);
  if (got != want) {
    printf("FAIL %s: %s, expected %s (%s)\n", what, regtrack_status_name(got), regtrack_status_name(want), msg);
    failures++;
  } else {
    printf("ok   %s: %s%s%s\n", what, regtrack_status_name(got), got ? ": " : "", got ? msg : "");
  }
}

int main(void) {
  regtrack_points p = {0};
  regtrack_batch b = {0};
  unsigned char pixels[40 * 30];
  regtrack_image image = {pixels, 40, 30, 40, REGTRACK_U8};
  double corners[8] = {5, 5, 30, 5, 30, 25, 5, 25};
  size_t i, n = 0;
  for (i = 0; i < sizeof pixels; i++) pixels[i] = (unsigned char)((i * 37 + (i / 40) * 11) % 251);

  expect(regtrack_points_new(NULL, &p), REGTRACK_NULL_POINTER, "NULL config");
  expect(regtrack_points_new("klt,window=2", &p), REGTRACK_INVALID_CONFIG, "bad config");
  expect(regtrack_points_new("klt", &p), REGTRACK_OK, "new point tracker");
  expect(regtrack_points_next_frame(p, NULL), REGTRACK_NULL_POINTER, "NULL image");
  image.stride = 10;
  expect(regtrack_points_next_frame(p, &image), REGTRACK_INVALID_ARGUMENT, "short stride");
  image.stride = 40;
  expect(regtrack_points_next_frame(p, &image), REGTRACK_OK, "first frame");
  expect(regtrack_points_live(p, NULL, 0, &n), REGTRACK_OK, "no live points yet");
  expect(regtrack_points_free(p), REGTRACK_OK, "free");
  expect(regtrack_points_free(p), REGTRACK_INVALID_HANDLE, "double free");
  expect(regtrack_points_next_frame(p, &image), REGTRACK_INVALID_HANDLE, "use after free");
  expect(regtrack_batch_new("esm/ssd/homography", &b), REGTRACK_OK, "new batch");
  expect(regtrack_batch_add(b, corners, NULL), REGTRACK_NO_FRAME, "patch before a frame");
  expect(regtrack_batch_next_frame(b, &image), REGTRACK_OK, "batch frame");
  expect(regtrack_batch_add(b, NULL, NULL), REGTRACK_NULL_POINTER, "NULL corners");
  expect(regtrack_batch_free(b), REGTRACK_OK, "free batch");
  expect(regtrack_batch_free(b), REGTRACK_INVALID_HANDLE, "double free batch");
  printf("%d failures\n", failures);
  return failures != 0;
}
