// Compiled with -fno-exceptions on purpose, never built by default: the runtime headers
// must refuse it with error.hpp's message, not with an error deep inside a header
// (ctest no_exceptions_refused builds this and expects that message).
#include <posegraft/runtime/pipeline.hpp>
