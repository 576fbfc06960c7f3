// Example C++ client of `taut serve`: every control tick it sends the structure matrix W and the
// wrench w to its session and gets the verified cable tensions back.  Protocol: docs/service.md
// (version 2: a tick with at most one soft term goes as one packed bin, its reply's tensions come as
// bin; a tick with more terms as the map fields).  Three sources of ticks:
//
//   --robot planar    a point mass hung from four cables at the corners of a 2 m square follows a
//                     circle of 0.3 m at one turn per second (W is 2x4);
//   --robot spatial   the platform of the MPI CableRobot Simulator (8 cables, 100 kg; anchors from
//                     taut's src/taut/data/cable_robot_simulator.toml) follows a circle of 0.3 m in
//                     the horizontal plane, orientation fixed (W is 6x8);
//   --replay FILE     problems read from a text file (e.g. the 5x6 crane ticks of taut's benchmark).
//
//   taut_client ENDPOINT [--robot planar|spatial | --replay FILE] [--backend NAME] [--ticks N]
//               [--max-rate N_PER_TICK] [--quiet]
//
// Prints one line per tick (unless --quiet): "tick K STATUS T t1 .. tn W w11 .. wmn w w1 .. wm
// residual R", W row-major and every number in full precision, so that a test can replay the same
// problems; then one line "round trip us: median M p99 P max X over N solves; server_time us: median S"
// (steady_clock around each solve's send and receive, the printing outside it).  Exit code 0 on
// success, 1 when the server refuses a request or does not answer in time, 2 on a bad argument.

#include <msgpack.hpp>
#include <zmq.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

// One tick's problem: W (m x n, row-major), w (m), bounds (n each) and soft terms 1/2 rho (a.T - b)^2.
struct Problem {
  int m = 0, n = 0;
  std::vector<double> W, w, t_min, t_max;
  struct Term {
    std::vector<double> a;
    double b = 0.0, rho = 0.0;
  };
  std::vector<Term> terms;
};

constexpr double kGravity = 9.81;  // m/s^2

// The planar point mass: 10 kg, four cables to the corners of a 2 m square, a circle of 0.3 m at 1 Hz.
Problem planar_tick(int k) {
  constexpr int kCables = 4;
  constexpr double kMass = 10.0, kHalfWidth = 1.0;
  const std::array<std::array<double, 2>, kCables> anchors{{{-kHalfWidth, -kHalfWidth}, {kHalfWidth, -kHalfWidth},
                                                           {kHalfWidth, kHalfWidth}, {-kHalfWidth, kHalfWidth}}};
  const double radius = 0.3, omega = 2.0 * M_PI, t = k * 0.001;  // m, rad/s, s (1 ms ticks)
  const double y = radius * std::cos(omega * t), z = radius * std::sin(omega * t);
  Problem problem;
  problem.m = 2;
  problem.n = kCables;
  problem.W.resize(2 * kCables);
  // Column i of W: the unit vector from the mass towards anchor i (force per newton of tension).
  for (int i = 0; i < kCables; ++i) {
    const double dy = anchors[i][0] - y, dz = anchors[i][1] - z, length = std::hypot(dy, dz);
    problem.W[0 * kCables + i] = dy / length;
    problem.W[1 * kCables + i] = dz / length;
  }
  // Newton: W T = m (a - g), gravity along -z, a of the circle.
  problem.w = {-kMass * omega * omega * y, kMass * (-omega * omega * z + kGravity)};
  problem.t_min.assign(kCables, 5.0);
  problem.t_max.assign(kCables, 500.0);
  return problem;
}

// The CableRobot Simulator's platform (taut's src/taut/data/cable_robot_simulator.toml, from CASPR):
// frame anchors a_i and platform anchors b_i in m, 100 kg with its centre of mass at the reference
// point P, cable limits 1000-14000 N.  P follows a horizontal circle of 0.3 m at 0.5 Hz around CASPR's
// initial position (5.9, 7.5, 4.3) m; the orientation stays the identity, so R b_i = b_i.
Problem spatial_tick(int k) {
  constexpr int kCables = 8;
  constexpr double kMass = 100.0;
  const double frame[kCables][3] = {{0.8, 14.9, 7.9},  {0.8, 14.9, 0.6}, {11.3, 14.6, 7.9}, {11.3, 14.6, 1.2},
                                    {11.2, 0.6, 7.9},  {11.2, 0.5, 1.2}, {0.42, 0.5, 8.0},  {0.42, 0.5, 0.7}};
  const double platform[kCables][3] = {{-1.4, 0.5, -0.7}, {-0.8, 1.2, 0.7},   {1.5, 0.4, -0.7}, {1.0, 1.1, 0.7},
                                       {0.8, -1.3, -0.7}, {1.4, -0.6, 0.7},  {-0.9, -1.2, -0.7}, {-1.4, -0.4, 0.7}};
  const double radius = 0.3, omega = M_PI, t = k * 0.001;  // m, rad/s (0.5 Hz), s
  const double p[3] = {5.9 + radius * std::cos(omega * t), 7.5 + radius * std::sin(omega * t), 4.3};
  const double a[3] = {-omega * omega * (p[0] - 5.9), -omega * omega * (p[1] - 7.5), 0.0};
  Problem problem;
  problem.m = 6;
  problem.n = kCables;
  problem.W.resize(6 * kCables);
  // Column i of W: [u_i; b_i x u_i], u_i the unit vector from the platform anchor to the frame anchor.
  for (int i = 0; i < kCables; ++i) {
    double u[3], length = 0.0;
    for (int j = 0; j < 3; ++j) {
      u[j] = frame[i][j] - (p[j] + platform[i][j]);
      length += u[j] * u[j];
    }
    length = std::sqrt(length);
    for (double& component : u) component /= length;
    const double* b = platform[i];
    const double moment[3] = {b[1] * u[2] - b[2] * u[1], b[2] * u[0] - b[0] * u[2], b[0] * u[1] - b[1] * u[0]};
    for (int j = 0; j < 3; ++j) {
      problem.W[j * kCables + i] = u[j];
      problem.W[(3 + j) * kCables + i] = moment[j];
    }
  }
  // Newton-Euler at P (the centre of mass, no rotation): W T = [m (a - g); 0], g = (0, 0, -9.81).
  problem.w = {kMass * a[0], kMass * a[1], kMass * (a[2] + kGravity), 0.0, 0.0, 0.0};
  problem.t_min.assign(kCables, 1000.0);
  problem.t_max.assign(kCables, 14000.0);
  return problem;
}

// Problems from a text file: the count, then per problem "m n k", W (m*n, row-major), w (m),
// t_min (n), t_max (n) and k terms of a (n), b, rho; numbers as text ("inf" allowed).
std::vector<Problem> read_problems(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("cannot read " + path);
  auto number = [&]() {
    std::string token;
    if (!(in >> token)) throw std::invalid_argument(path + ": ends too early");
    char* end = nullptr;
    const double value = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0') throw std::invalid_argument(path + ": not a number: " + token);
    return value;
  };
  auto values = [&](std::size_t count) {
    std::vector<double> out(count);
    for (double& value : out) value = number();
    return out;
  };
  std::vector<Problem> problems(static_cast<std::size_t>(number()));
  for (Problem& problem : problems) {
    problem.m = static_cast<int>(number());
    problem.n = static_cast<int>(number());
    const int terms = static_cast<int>(number());
    const std::size_t m = static_cast<std::size_t>(problem.m), n = static_cast<std::size_t>(problem.n);
    problem.W = values(m * n);
    problem.w = values(m);
    problem.t_min = values(n);
    problem.t_max = values(n);
    for (int k = 0; k < terms; ++k) {
      Problem::Term term;
      term.a = values(n);
      term.b = number();
      term.rho = number();
      problem.terms.push_back(term);
    }
  }
  return problems;
}

// An array as the protocol wants it: {"shape": [...], "data": <bin of little-endian float64>}.
void pack_array(msgpack::packer<msgpack::sbuffer>& out, const std::vector<double>& values,
                const std::vector<std::uint32_t>& shape) {
  std::vector<char> bytes(8 * values.size());
  for (std::size_t i = 0; i < values.size(); ++i) {
    std::uint64_t bits;
    std::memcpy(&bits, &values[i], 8);
    for (int b = 0; b < 8; ++b) bytes[8 * i + b] = static_cast<char>((bits >> (8 * b)) & 0xff);  // little-endian
  }
  out.pack_map(2);
  out.pack("shape");
  out.pack(shape);
  out.pack("data");
  out.pack_bin(static_cast<std::uint32_t>(bytes.size()));
  out.pack_bin_body(bytes.data(), static_cast<std::uint32_t>(bytes.size()));
}

// Append values as little-endian float64 bytes.
void append_le(std::vector<char>& bytes, const double* values, std::size_t count) {
  for (std::size_t i = 0; i < count; ++i) {
    std::uint64_t bits;
    std::memcpy(&bits, &values[i], 8);
    for (int b = 0; b < 8; ++b) bytes.push_back(static_cast<char>((bits >> (8 * b)) & 0xff));
  }
}

// A per-cable vector in a packed problem: code 1 and one number when every cable has the same, else code 2.
std::uint8_t append_per_cable(std::vector<char>& bytes, const std::vector<double>& values) {
  const bool same = std::all_of(values.begin(), values.end(), [&](double value) {
    return std::memcmp(&value, &values.front(), 8) == 0;  // the same bits (-0.0 is not 0.0)
  });
  append_le(bytes, values.data(), same ? 1 : values.size());
  return same ? 1 : 2;
}

// The packed problem of a tick with at most one term (docs/service.md, "the packed problem"): a 16-byte
// header (m, n as uint16; codes of t_min, t_max, weights, t_ref; the number of terms; 7 zero bytes), then
// W row-major, w, the bounds, the term's a, b, rho, all little-endian float64.
std::vector<char> packed_problem(const Problem& problem) {
  std::vector<char> bytes(16, 0);
  bytes[0] = static_cast<char>(problem.m & 0xff);
  bytes[1] = static_cast<char>(problem.m >> 8);
  bytes[2] = static_cast<char>(problem.n & 0xff);
  bytes[3] = static_cast<char>(problem.n >> 8);
  append_le(bytes, problem.W.data(), problem.W.size());
  append_le(bytes, problem.w.data(), problem.w.size());
  bytes[4] = static_cast<char>(append_per_cable(bytes, problem.t_min));
  bytes[5] = static_cast<char>(append_per_cable(bytes, problem.t_max));
  // bytes[6], bytes[7]: weights and t_ref not sent (code 0: the defaults 1 and 0)
  bytes[8] = static_cast<char>(problem.terms.size());
  for (const Problem::Term& term : problem.terms) {
    append_le(bytes, term.a.data(), term.a.size());
    append_le(bytes, &term.b, 1);
    append_le(bytes, &term.rho, 1);
  }
  return bytes;
}

// A float64 vector from a bin of little-endian bytes (the tensions of a version 2 reply).
std::vector<double> unpack_vector(const msgpack::object& data) {
  if (data.type != msgpack::type::BIN || data.via.bin.size % 8 != 0) throw std::runtime_error("not a float64 bin");
  std::vector<double> values(data.via.bin.size / 8);
  for (std::size_t i = 0; i < values.size(); ++i) {
    std::uint64_t bits = 0;
    for (int b = 0; b < 8; ++b)
      bits |= static_cast<std::uint64_t>(static_cast<unsigned char>(data.via.bin.ptr[8 * i + b])) << (8 * b);
    std::memcpy(&values[i], &bits, 8);
  }
  return values;
}

const msgpack::object& field(const msgpack::object& map, const std::string& key) {
  for (std::uint32_t i = 0; i < map.via.map.size; ++i)
    if (map.via.map.ptr[i].key.as<std::string>() == key) return map.via.map.ptr[i].val;
  throw std::runtime_error("reply has no field " + key);
}

class TautClient {
 public:
  explicit TautClient(const std::string& endpoint, int timeout_ms = 2000)
      : socket_(context_, zmq::socket_type::req) {
    socket_.set(zmq::sockopt::rcvtimeo, timeout_ms);
    socket_.set(zmq::sockopt::sndtimeo, timeout_ms);
    socket_.set(zmq::sockopt::linger, 0);
    socket_.connect(endpoint);
  }

  // Send one request (a msgpack map written by `body`), return the reply; throws on an error reply.
  template <typename Body>
  msgpack::object_handle call(const char* op, std::uint32_t fields, Body body) {
    msgpack::sbuffer buffer;
    msgpack::packer<msgpack::sbuffer> out(&buffer);
    out.pack_map(3 + fields);
    out.pack("v"); out.pack(2);
    out.pack("op"); out.pack(op);
    out.pack("id"); out.pack(++next_id_);
    body(out);
    if (!socket_.send(zmq::buffer(buffer.data(), buffer.size()), zmq::send_flags::none))
      throw std::runtime_error("no connection took the request in time");
    zmq::message_t reply;
    // A REQ socket that timed out must be closed and made anew before the next request.
    if (!socket_.recv(reply, zmq::recv_flags::none)) throw std::runtime_error("no reply in time (server gone?)");
    msgpack::object_handle handle = msgpack::unpack(static_cast<const char*>(reply.data()), reply.size());
    const msgpack::object& map = handle.get();
    if (!field(map, "ok").as<bool>())
      throw std::runtime_error(field(map, "code").as<std::string>() + ": " + field(map, "message").as<std::string>());
    return handle;
  }

 private:
  zmq::context_t context_;
  zmq::socket_t socket_;
  std::uint64_t next_id_ = 0;
};

// The nearest-rank percentile of sorted values.
double percentile(const std::vector<double>& sorted, double fraction) {
  const std::size_t rank = static_cast<std::size_t>(std::ceil(fraction * static_cast<double>(sorted.size())));
  return sorted[std::min(sorted.size(), std::max<std::size_t>(rank, 1)) - 1];
}

int usage(const char* program) {
  std::fprintf(stderr,
               "usage: %s ENDPOINT [--robot planar|spatial | --replay FILE] [--backend NAME] [--ticks N] "
               "[--max-rate N_PER_TICK] [--quiet]\n",
               program);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return usage(argv[0]);
  const std::string endpoint = argv[1];
  std::string robot = "planar", replay, backend = "qpsolvers:daqp";
  int ticks = 50;
  double max_rate = 0.0;  // N per tick; 0: no rate limit
  bool quiet = false;
  try {
    for (int i = 2; i < argc; ++i) {
      const std::string flag = argv[i];
      if (flag == "--quiet") {
        quiet = true;
        continue;
      }
      if (i + 1 >= argc) return usage(argv[0]);
      const std::string value = argv[++i];
      if (flag == "--robot") robot = value;
      else if (flag == "--replay") replay = value;
      else if (flag == "--backend") backend = value;
      else if (flag == "--ticks") ticks = std::stoi(value);
      else if (flag == "--max-rate") max_rate = std::stod(value);
      else return usage(argv[0]);
    }
  } catch (const std::exception&) {
    return usage(argv[0]);
  }
  if (robot != "planar" && robot != "spatial") return usage(argv[0]);
  std::vector<Problem> recorded;
  try {
    if (!replay.empty()) recorded = read_problems(replay);
  } catch (const std::exception& error) {
    std::fprintf(stderr, "taut_client: %s\n", error.what());
    return 2;
  }
  if (!replay.empty() && recorded.empty()) return usage(argv[0]);
  std::vector<double> round_trips, server_times;
  try {
    TautClient client(endpoint);
    const int cables = recorded.empty() ? (robot == "planar" ? 4 : 8) : recorded.front().n;
    const int rows = recorded.empty() ? (robot == "planar" ? 2 : 6) : recorded.front().m;
    auto opened = client.call("open", 4, [&](auto& out) {
      out.pack("reply"); out.pack_array(0);  // no multipliers, no info: what this loop reads
      out.pack("settings");
      out.pack_map(max_rate > 0.0 ? 2 : 1);
      out.pack("backend"); out.pack(backend);
      if (max_rate > 0.0) { out.pack("max_rate"); out.pack(max_rate); }
      out.pack("n"); out.pack(cables);
      out.pack("m"); out.pack(rows);
    });
    const std::string session = field(opened.get(), "session").as<std::string>();
    for (int k = 0; k < ticks; ++k) {
      const Problem problem = !recorded.empty() ? recorded[static_cast<std::size_t>(k) % recorded.size()]
                              : robot == "planar" ? planar_tick(k) : spatial_tick(k);
      const std::uint32_t m = static_cast<std::uint32_t>(problem.m), n = static_cast<std::uint32_t>(problem.n);
      const auto sent = std::chrono::steady_clock::now();
      const bool packed = problem.terms.size() <= 1;
      auto solved = client.call("solve", packed ? 2 : 6, [&](auto& out) {
        out.pack("session"); out.pack(session);
        if (packed) {
          const std::vector<char> bytes = packed_problem(problem);
          out.pack("problem");
          out.pack_bin(static_cast<std::uint32_t>(bytes.size()));
          out.pack_bin_body(bytes.data(), static_cast<std::uint32_t>(bytes.size()));
          return;
        }
        out.pack("W"); pack_array(out, problem.W, {m, n});
        out.pack("w"); pack_array(out, problem.w, {m});
        out.pack("t_min"); pack_array(out, problem.t_min, {n});
        out.pack("t_max"); pack_array(out, problem.t_max, {n});
        out.pack("terms");
        out.pack_array(static_cast<std::uint32_t>(problem.terms.size()));
        for (const Problem::Term& term : problem.terms) {
          out.pack_map(3);
          out.pack("a"); pack_array(out, term.a, {n});
          out.pack("b"); out.pack(term.b);
          out.pack("rho"); out.pack(term.rho);
        }
      });
      const msgpack::object& reply = solved.get();
      const std::vector<double> tensions = unpack_vector(field(reply, "tensions"));
      round_trips.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - sent).count());
      server_times.push_back(1e6 * field(reply, "server_time").as<double>());
      if (quiet) continue;
      std::printf("tick %d %s T", k, field(reply, "status").as<std::string>().c_str());
      for (double value : tensions) std::printf(" %.17g", value);
      std::printf(" W");
      for (double value : problem.W) std::printf(" %.17g", value);
      std::printf(" w");
      for (double value : problem.w) std::printf(" %.17g", value);
      std::printf(" residual %.3g\n", field(reply, "wrench_residual").as<double>());
    }
    client.call("close", 1, [&](auto& out) { out.pack("session"); out.pack(session); });
  } catch (const std::exception& error) {
    std::fprintf(stderr, "taut_client: %s\n", error.what());
    return 1;
  }
  if (!round_trips.empty()) {
    std::sort(round_trips.begin(), round_trips.end());
    std::sort(server_times.begin(), server_times.end());
    std::printf("round trip us: median %.1f p99 %.1f max %.1f over %zu solves; server_time us: median %.1f\n",
                percentile(round_trips, 0.5), percentile(round_trips, 0.99), round_trips.back(), round_trips.size(),
                percentile(server_times, 0.5));
  }
  return 0;
}
