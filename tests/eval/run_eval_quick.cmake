# Runs `posegraft-eval --quick` twice on the sample data and checks the report.
# Inputs: EVAL (the program), DATA (examples/data), WORK (a scratch folder).
foreach(var EVAL DATA WORK)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "run_eval_quick.cmake: -D${var}=... is required")
  endif()
endforeach()

foreach(run a b)
  file(REMOVE_RECURSE ${WORK}/${run})
  execute_process(
    COMMAND ${EVAL} --quick --quiet --data ${DATA}/cmu --kinect ${DATA}/kinect --out ${WORK}/${run}
    RESULT_VARIABLE rc ERROR_VARIABLE err OUTPUT_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "posegraft-eval --quick (run ${run}) failed with ${rc}:\n${err}${out}")
  endif()
endforeach()

set(dir ${WORK}/a)
foreach(f report.md numbers.tsv error_per_fault_type.svg error_over_time.svg strips.svg kinect_strip.svg)
  if(NOT EXISTS ${dir}/${f})
    message(FATAL_ERROR "posegraft-eval --quick did not write ${f}")
  endif()
endforeach()
foreach(f error_per_fault_type.svg error_over_time.svg strips.svg kinect_strip.svg)
  file(READ ${dir}/${f} svg)
  string(FIND "${svg}" "<svg " open)
  string(FIND "${svg}" "</svg>" close)
  string(FIND "${svg}" "<circle" circle)
  string(FIND "${svg}" "<rect x=" rect)
  if(open EQUAL -1 OR close EQUAL -1 OR (circle EQUAL -1 AND rect EQUAL -1))
    message(FATAL_ERROR "${f}: not a complete SVG with drawn content")
  endif()
endforeach()

file(READ ${dir}/report.md report)
foreach(text
    "## Protocol" "## Data" "## Results" "## Error per fault type" "## Per held-out subject" "## Detection"
    "## Error over time" "## Figure-2 strips" "## Do no harm (posegraft, at 30 Hz)" "## Real Kinect v2 recordings" "## Acceptance" "## Timing (not deterministic)"
    "| raw input |" "| hold last tracked |" "| Kinect SDK Holt filter |" "| One Euro filter |"
    "| full-pose nearest neighbour |" "| **posegraft** |" "| posegraft, beta = 0 |"
    "| posegraft without sensor cue |" "| posegraft without continuity cue |"
    "| posegraft with the range-of-motion cue on |" "| posegraft without interference cue |"
    "| posegraft without hierarchy cue |" "Ges01_wavehand.csv" "](strips.svg)" "](error_over_time.svg)"
    "](error_per_fault_type.svg)" "](kinect_strip.svg)")
  string(FIND "${report}" "${text}" pos)
  if(pos EQUAL -1)
    message(FATAL_ERROR "report.md lacks '${text}'")
  endif()
endforeach()

# Numbers: present, finite where they must be, and identical between the two runs.
file(STRINGS ${WORK}/a/numbers.tsv lines_a)
file(STRINGS ${WORK}/b/numbers.tsv lines_b)
if(NOT lines_a STREQUAL lines_b)
  message(FATAL_ERROR "numbers.tsv differs between two runs with the same options: the evaluation is not deterministic")
endif()
file(READ ${WORK}/a/numbers.tsv numbers)
# Every key present with a finite number, and some faults injected.
function(check_numbers what numbers)
  foreach(key ${ARGN})
    string(REGEX MATCH "(^|\n)${key}\t([^\n]*)" m "${numbers}")
    if(NOT m)
      message(FATAL_ERROR "${what}: numbers.tsv lacks ${key}")
    endif()
    set(v "${CMAKE_MATCH_2}")
    if(NOT v MATCHES "^[0-9]+(\\.[0-9]+)?$")
      message(FATAL_ERROR "${what}: numbers.tsv: ${key} = '${v}' is not a finite number")
    endif()
  endforeach()
  string(REGEX MATCH "(^|\n)faulty_frames\t([0-9]+)" m "${numbers}")
  if(CMAKE_MATCH_2 EQUAL 0)
    message(FATAL_ERROR "${what}: the quick evaluation injected no faults")
  endif()
endfunction()
check_numbers("--quick" "${numbers}" frames faulty_frames raw.faulty_mm ours.faulty_mm robust.clean_mean_mm robust.clean_max_mm
              robust.far_flagged_pct robust.release_p95_s robust.clips_worse robust.precision_pct ours.clean_mm ours.recall_pct
              holt.faulty_mm one_euro.faulty_mm nearest_pose.faulty_mm kinect.Ges01_wavehand.csv.dev_ours_mm)

# The report without its timing section is the same in both runs too (the command
# line names the output folder, so it is left out).
file(READ ${WORK}/b/report.md report_b)
foreach(which a b)
  if(which STREQUAL a)
    set(r "${report}")
  else()
    set(r "${report_b}")
  endif()
  string(FIND "${r}" "## Timing (not deterministic)" cut)
  string(SUBSTRING "${r}" 0 ${cut} r)
  string(REGEX REPLACE "Command: `[^`]*`" "" r "${r}")
  set(stripped_${which} "${r}")
endforeach()
if(NOT stripped_a STREQUAL stripped_b)
  message(FATAL_ERROR "report.md (without timings) differs between two runs")
endif()

# One more --quick run without the Kinect part, `args` added; its report must contain
# `text`; sets `numbers_out` to its numbers.tsv.
function(run_variant name text numbers_out)
  execute_process(
    COMMAND ${EVAL} --quick --quiet --no-kinect ${ARGN} --data ${DATA}/cmu --out ${WORK}/${name}
    RESULT_VARIABLE rc ERROR_VARIABLE err OUTPUT_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "posegraft-eval --quick ${ARGN} failed with ${rc}:\n${err}${out}")
  endif()
  file(READ ${WORK}/${name}/report.md report_variant)
  string(FIND "${report_variant}" "${text}" pos)
  if(pos EQUAL -1)
    message(FATAL_ERROR "posegraft-eval --quick ${ARGN}: report.md lacks '${text}'")
  endif()
  file(READ ${WORK}/${name}/numbers.tsv numbers)
  set(${numbers_out} "${numbers}" PARENT_SCOPE)
endfunction()

# Another rate and long faults: the do-no-harm figures at 120 Hz with faults of 3-5 s.
run_variant(rate120 "## Do no harm (posegraft, at 120 Hz)" numbers120 --rate 120 --min-duration 3 --max-duration 5)
check_numbers("--quick --rate 120" "${numbers120}" faulty_frames robust.clean_mean_mm robust.release_p95_s robust.release_events)

# Oracle labels: every corrupted joint marked missing, the replacement judged alone.
run_variant(oracle "Oracle labels (`--oracle-labels`)" numbers_oracle --oracle-labels)
check_numbers("--quick --oracle-labels" "${numbers_oracle}" faulty_frames ours.faulty_mm hold_last.faulty_mm)
# perfect detection: every corrupted joint-frame flagged (missing)
string(REGEX MATCH "(^|\n)ours.recall_pct\t([^\n]*)" m "${numbers_oracle}")
if(NOT CMAKE_MATCH_2 STREQUAL "100.0")
  message(FATAL_ERROR "--oracle-labels: recall ${CMAKE_MATCH_2} %, expected 100.0")
endif()
# Gradual faults (--onset): the protocol says so, and the faults differ from the sudden ones.
run_variant(onset "onset 0.30 s (folds, hyperextensions, jitter and inferred guesses grow in" numbers_onset --onset 0.3)
check_numbers("--quick --onset 0.3" "${numbers_onset}" faulty_frames ours.faulty_mm raw.faulty_mm)
# run a (sudden faults) is the reference: its protocol names onset 0, its raw error differs
string(FIND "${report}" "onset 0.00 s" pos)
if(pos EQUAL -1)
  message(FATAL_ERROR "report.md of run a lacks 'onset 0.00 s'")
endif()
string(REGEX MATCH "(^|\n)raw.faulty_mm\t([^\n]*)" m "${numbers_onset}")
set(raw_onset "${CMAKE_MATCH_2}")
file(READ ${WORK}/a/numbers.tsv numbers_sudden)
string(REGEX MATCH "(^|\n)raw.faulty_mm\t([^\n]*)" m "${numbers_sudden}")
if(raw_onset STREQUAL CMAKE_MATCH_2)
  message(FATAL_ERROR "--onset 0.3: raw faulty-frame error ${raw_onset} mm, the same as sudden faults'")
endif()
message(STATUS "posegraft-eval --quick: report complete and deterministic; 120 Hz with long faults, oracle labels and gradual faults complete")
