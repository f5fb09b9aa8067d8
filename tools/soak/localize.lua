-- wrk script for tools/soak.sh: POSTs the localize bodies of $FABLOC_SOAK_BODIES (one JSON object
-- per line) in turn, and counts the answers by HTTP status, so the soak can tell an overload
-- (503, expected near saturation) from an unexpected error.
local bodies = {}
for line in io.lines(os.getenv("FABLOC_SOAK_BODIES")) do
  bodies[#bodies + 1] = line
end

local threads = {}
function setup(thread)
  table.insert(threads, thread)
end

local next_body = 0
counts = {}  -- global: done() reads it from each thread

function init(args)
  next_body = math.random(#bodies)
end

function request()
  next_body = next_body % #bodies + 1
  return wrk.format("POST", nil, {["Content-Type"] = "application/json"}, bodies[next_body])
end

function response(status, headers, body)
  counts[status] = (counts[status] or 0) + 1
end

function done(summary, latency, requests)
  local total = {}
  for _, thread in ipairs(threads) do
    for status, n in pairs(thread:get("counts")) do
      total[status] = (total[status] or 0) + n
    end
  end
  for status, n in pairs(total) do
    io.write(string.format("soak-status %d %d\n", status, n))
  end
  local e = summary.errors
  io.write(string.format("soak-socket-errors %d %d %d %d\n", e.connect, e.read, e.write, e.timeout))
  io.write(string.format("soak-requests %d\n", summary.requests))
  io.write(string.format("soak-latency-ms p50 %.3f p99 %.3f max %.3f\n", latency:percentile(50) / 1000,
                         latency:percentile(99) / 1000, latency.max / 1000))
end
