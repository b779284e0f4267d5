#!/bin/sh
# Mutation loop: 20,000 seeded mutations of each fixture through each reader; each child runs
# under `ulimit -v 1048576` (1 GiB address space), a hang is no answer within 2 s.
cd "$(dirname "$0")"
B=target/release/readers-compare
D=../../tests/data/formats
N=${N:-20000}
LIM=${LIM:-1048576}
{
for f in shape_ascii.ply shape_le.ply shape_be.ply; do
  /usr/bin/time -f "    max RSS %M KB" nice -n 19 $B mutdrive ours-ply $D/$f $N $LIM
  /usr/bin/time -f "    max RSS %M KB" nice -n 19 $B mutdrive ply-rs-bw $D/$f $N $LIM
done
/usr/bin/time -f "    max RSS %M KB" nice -n 19 $B mutdrive ours-xyz ../../tests/data/peer/robust_cloud.xyz $N $LIM
} > mut_a.txt 2>&1 &
{
for f in shape_ascii.stl shape_binary.stl; do
  /usr/bin/time -f "    max RSS %M KB" nice -n 19 $B mutdrive ours-stl $D/$f $N $LIM
  /usr/bin/time -f "    max RSS %M KB" nice -n 19 $B mutdrive stl_io $D/$f $N $LIM
done
/usr/bin/time -f "    max RSS %M KB" nice -n 19 $B mutdrive ours-off $D/shape.off $N $LIM
/usr/bin/time -f "    max RSS %M KB" nice -n 19 $B mutdrive off-rs $D/shape.off $N $LIM
/usr/bin/time -f "    max RSS %M KB" nice -n 19 $B mutdrive ours-off ../../tests/data/peer/icosphere.off $N $LIM
/usr/bin/time -f "    max RSS %M KB" nice -n 19 $B mutdrive off-rs ../../tests/data/peer/icosphere.off $N $LIM
} > mut_b.txt 2>&1 &
wait
cat mut_a.txt mut_b.txt > mutation.txt
