# Bed thickness from a fidelity_probe snapshot CSV: mean over (snapshot, 5 d bin) of the
# interquartile range of particle heights above the base. Usage: mawk -f bench/snapshot_iqr.awk RUN.snap.csv
BEGIN{FS=","}
NR>1{k=$1","int($2/5); n[k]++; z[k SUBSEP n[k]]=$3+0}
END{s=0;c=0;
 for(k in n){m=n[k]; if(m<8) continue;
  for(i=1;i<=m;i++) a[i]=z[k SUBSEP i];
  for(i=2;i<=m;i++){v=a[i]; j=i-1; while(j>0 && a[j]>v){a[j+1]=a[j]; j--} a[j+1]=v}
  s+=a[int(0.75*m)+1]-a[int(0.25*m)+1]; c++}
 printf "%-32s bin IQR of z: %.2f d\n", FILENAME, s/c}
