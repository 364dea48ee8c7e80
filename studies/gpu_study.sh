#!/usr/bin/env bash
# One device call of a study: restore its state, run it until a deadline, stop it, pack it into $OUT.
#
#   bash studies/gpu_study.sh <study.yaml> <seconds> [key=value ...]
#
# <seconds> is this script's whole budget; the study is killed MARGIN seconds before it ends (a
# killed study resumes: at most the generation in progress, or the PPO task in progress, is lost
# per cell) and the rest is for stopping it and packing. The next call carries the pack back in.
# docs/results.md, "Runs across device calls".
#
# environment:
#   OUT       the call's folder whose files come back (required)
#   STATE_IN  a folder holding a pack (state.manifest.json, state.partNN) from an earlier call;
#             default .gpustate (carried in), unused when it holds no manifest
#   RECORD    a committed record whose finished cells the study skips; default studies/record/<name>
#   EVOLVED   committed records (space-separated) whose finished evolutions the study evaluates
#             without evolving them again (`shipping restore-evolved`: same evolution, any eval);
#             e.g. studies/record/gpu_paper_envs512, whose 512-world scores were null; default none
#   WORK      where the study folder lives on this machine; default /tmp/gpu_study/<name>
#   MARGIN    seconds kept for stopping, packing and the record; default 60
#   PYTHON    default python3
#   MPS       1: run the study under CUDA MPS (a control daemon for this call, stopped at the end), so
#             that the runs sharing the GPU run their kernels side by side instead of in turns
#             (docs/benchmarks.md, "Packing study runs on one GPU": 8.1x at 16 runs, 1.8x without)
#
# In $OUT: state.manifest.json + state.part00.. (the pack, fit=true: it always fits), record.tar.gz
# (the record of every finished cell: extract it into studies/record/), gpu_study.log (the study's
# output). Exit code: the study's (0 all finished, 1 not yet or failures), 2 for bad input or a
# failed pack.
set -uo pipefail

die() { echo "error: $1" >&2; exit 2; }
# the session of a process, from /proc (field 6 of stat, counted after the command's closing parenthesis)
session_of() { awk '{sub(/.*\) /, ""); print $4}' "/proc/$1/stat" 2>/dev/null; }
in_session() { for d in /proc/[0-9]*; do [ "$(session_of "${d#/proc/}")" = "$1" ] && echo "${d#/proc/}"; done; }
[ $# -ge 2 ] || die "usage: bash studies/gpu_study.sh <study.yaml> <seconds> [key=value ...]"
yaml=$1; budget=$2; shift 2
[ -f "$yaml" ] || die "study: '$yaml' is not a file (a study YAML, e.g. studies/smoke.yaml)"
[ -n "${OUT:-}" ] && [ -d "$OUT" ] || die "OUT: the call's output folder must be set and exist"
margin=${MARGIN:-60}
[[ $margin =~ ^[0-9]+$ ]] || die "MARGIN: '$margin' is not a whole number of seconds"
[[ $budget =~ ^[0-9]+$ ]] && [ "$budget" -gt "$margin" ] || die "seconds: '$budget' must be a whole number above MARGIN ($margin)"
name=$(basename "$yaml" .yaml)
py=${PYTHON:-python3}
work=${WORK:-/tmp/gpu_study/$name}
state_in=${STATE_IN:-.gpustate}
record=${RECORD:-studies/record/$name}
log=$OUT/gpu_study.log
t0=$(date +%s)
deadline=$((t0 + budget - margin))

# before anything is unpacked: a machine without MPS is refused at once, not after the restore
if [ "${MPS:-0}" = 1 ]; then
    command -v nvidia-cuda-mps-control >/dev/null || die "MPS: no nvidia-cuda-mps-control on this machine (run without MPS=1)"
    export CUDA_MPS_PIPE_DIRECTORY=${CUDA_MPS_PIPE_DIRECTORY:-/tmp/mps_pipe} CUDA_MPS_LOG_DIRECTORY=${CUDA_MPS_LOG_DIRECTORY:-/tmp/mps_log}
    mkdir -p "$CUDA_MPS_PIPE_DIRECTORY" "$CUDA_MPS_LOG_DIRECTORY"
    echo get_server_list | nvidia-cuda-mps-control >/dev/null 2>&1 || nvidia-cuda-mps-control -d >/dev/null 2>&1 \
        || die "MPS: nvidia-cuda-mps-control -d failed (run without MPS=1)"
fi

# the carried pack is the state the last call ended with: it replaces whatever this machine holds
if [ -f "$state_in/state.manifest.json" ]; then
    rm -rf "$work"
    $py -m tame_warp.shipping unpack "$state_in" "$work" || exit 2
elif [ -d "$work" ]; then
    echo "no pack in $state_in: resuming $work as this machine left it"
else
    echo "no pack in $state_in: starting $work fresh"
fi
if [ -d "$record/runs" ]; then  # cells finished elsewhere (another machine, the CPU) are not redone
    $py -m tame_warp.shipping restore "$record" "$yaml" "out=$work" "$@" || exit 2
fi
for evolved in ${EVOLVED:-}; do  # evolutions finished elsewhere: only their evaluation is left
    $py -m tame_warp.shipping restore-evolved "$evolved" "$yaml" "out=$work" "$@" || exit 2
done

# the study in a session of its own, so that it and every Ray process it starts can be found and killed
setsid $py -u -m tame_warp.study "$yaml" "out=$work" "$@" >>"$log" 2>&1 &
sid=$!
sleep 1
if kill -0 "$sid" 2>/dev/null && [ "$(session_of "$sid")" != "$sid" ]; then
    die "setsid: the study did not become a session leader (pid $sid); it cannot be stopped at the deadline"
fi
killed=0
while kill -0 "$sid" 2>/dev/null; do
    if [ "$(date +%s)" -ge "$deadline" ]; then
        echo "deadline: stopping the study after $(( $(date +%s) - t0 )) s"
        disown "$sid" 2>/dev/null  # its end is ours: no job-killed notice from bash
        kill -KILL -- "-$sid" 2>/dev/null
        for _ in $(seq 60); do  # Ray's workers have process groups of their own in the same session
            pids=$(in_session "$sid")
            [ -z "$pids" ] && break
            for p in $pids; do kill -KILL "$p" 2>/dev/null; done
            sleep 0.5
        done
        killed=1
        break
    fi
    sleep 1
done
wait "$sid" 2>/dev/null
rc=$?
[ "$killed" = 1 ] && rc=1
tail -n 30 "$log"

# the pack first: it is what the next call needs; the record (slower: it writes the table) after it
$py -m tame_warp.shipping pack "$work" "$OUT" fit=true || exit 2
rec=$(mktemp -d)
$py -m tame_warp.shipping record "$work" "$rec/$name" >/dev/null || exit 2
tar -czf "$OUT/record.tar.gz" -C "$rec" "$name" && rm -rf "$rec"
$py - "$OUT/state.manifest.json" <<'EOF'
import json, sys
m = json.load(open(sys.argv[1]))
print("cells:", ", ".join(f"{k} {v}" for k, v in sorted(m["status"].items())),
      "| left out unfinished:", ", ".join(m["dropped_cells"]) or "none")
EOF
[ "${MPS:-0}" = 1 ] && (echo quit | nvidia-cuda-mps-control >/dev/null 2>&1)
echo "call: $(( $(date +%s) - t0 )) s of $budget, study exit $rc"
exit "$rc"
