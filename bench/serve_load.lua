-- wrk script for bench/bench_serve.sh: cycles through the /render paths of an orbit (OOC_PATHS, one
-- per line in a file) and prints one machine-readable line at the end.
local paths = {}
local file = assert(io.open(os.getenv("OOC_PATHS"), "r"))
for line in file:lines() do paths[#paths + 1] = line end
file:close()

local counter = 0
request = function()
  counter = counter + 1
  return wrk.format("GET", paths[(counter % #paths) + 1])
end

local non_ok = 0
response = function(status, headers, body)
  if status ~= 200 then non_ok = non_ok + 1 end
end

done = function(summary, latency, requests)
  local e = summary.errors
  io.write(string.format("RESULT requests=%d duration_s=%.3f p50_ms=%.1f p99_ms=%.1f max_ms=%.1f connect=%d read=%d write=%d timeout=%d status=%d\n",
    summary.requests, summary.duration / 1e6, latency:percentile(50) / 1e3, latency:percentile(99) / 1e3, latency.max / 1e3,
    e.connect, e.read, e.write, e.timeout, e.status))
end
