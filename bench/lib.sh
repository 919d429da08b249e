# Helpers of the benchmark scripts (sourced, not run).
# median: the median of the numbers on stdin, one per line.
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
# jget FILE KEY: the value of KEY in the JSON object in FILE.
jget() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])" "$1" "$2"; }
# now: seconds since the epoch, with nanoseconds.
now() { date +%s.%N; }
